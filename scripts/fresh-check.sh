#!/usr/bin/env bash
# Proves the README's two commands on a Debian root that never saw the
# project: builds a throwaway root from Debian's packages with mmdebstrap
# (minbase: apt, dpkg, bash and coreutils, plus git to clone), clones the
# repository's committed HEAD into it and runs, as a new user would,
#   scripts/demo.sh    then    scripts/test.sh
# inside it (chroot), then checks that scripts/install-deps.sh names a
# Python module that was removed after its package was installed.
# Prints how long each step took. Not part of CI: every package is installed
# and everything is built from a cold compiler cache (2 h 15 min in all, once,
# on a 2-core machine that other builds kept at load 20-30; a quiet machine
# has not been timed). Run it whenever the dependencies change.
#
#   scripts/fresh-check.sh [--keep] [--skip-demo] [--dir DIR]
#     --keep       leave the root in place (it is deleted by default)
#     --skip-demo  run only the test command
#     --dir DIR    build the root in DIR (default: a new /var/tmp/tdh-fresh.*)
# Needs root (chroot and mounts). /dev/kvm is bound into the root when the
# host has it, so the SocketCAN VM tests run as fast as on the host.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
src="$PWD"
keep=0 demo=1 root=""
while (($#)); do
  case "$1" in
    --keep) keep=1 ;;
    --skip-demo) demo=0 ;;
    --dir) root="$2"; shift ;;
    *) echo "usage: scripts/fresh-check.sh [--keep] [--skip-demo] [--dir DIR]" >&2; exit 2 ;;
  esac
  shift
done
if [[ $(id -u) -ne 0 ]]; then
  echo "fresh-check: needs root (mmdebstrap, chroot, mounts)" >&2
  exit 2
fi
if ! git diff --quiet HEAD 2>/dev/null; then
  echo "fresh-check: note: uncommitted changes are not checked; the root gets HEAD ($(git rev-parse --short HEAD))" >&2
fi
[[ -n $root ]] || root=$(mktemp -d /var/tmp/tdh-fresh.XXXXXX)
mkdir -p "$root"
log="$root.log"
: >"$log"
declare -a step_names step_secs step_status
step() {  # step NAME COMMAND...: runs it, records its time and status
  local name="$1"; shift
  local t0=$SECONDS rc=0
  echo "fresh-check: == $name" | tee -a "$log"
  "$@" 2>&1 | tee -a "$log" || rc=$?
  step_names+=("$name") step_secs+=($((SECONDS - t0))) step_status+=("$rc")
  return "$rc"
}
mounted=()
cleanup() {
  local i
  for ((i = ${#mounted[@]} - 1; i >= 0; i--)); do umount -l "${mounted[i]}" 2>/dev/null || true; done
  if ((keep)); then echo "fresh-check: root kept at $root"; else rm -rf --one-file-system "$root"; fi
}
trap cleanup EXIT
summary() {
  echo
  echo "| step | time | result |"
  echo "|---|---|---|"
  local i
  for i in "${!step_names[@]}"; do
    printf '| %s | %dm%02ds | %s |\n' "${step_names[i]}" $((step_secs[i] / 60)) $((step_secs[i] % 60)) \
      "$([[ ${step_status[i]} == 0 ]] && echo ok || echo "FAILED (exit ${step_status[i]})")"
  done
  echo "(full log: $log)"
}

if ! command -v mmdebstrap >/dev/null; then
  step "install mmdebstrap on the host" bash -c \
    'DEBIAN_FRONTEND=noninteractive apt-get -o DPkg::Lock::Timeout=600 update -qq &&
     DEBIAN_FRONTEND=noninteractive apt-get -o DPkg::Lock::Timeout=600 install -y -qq --no-install-recommends mmdebstrap >/dev/null'
fi
. /etc/os-release
suite="${VERSION_CODENAME:?/etc/os-release names no VERSION_CODENAME}"
mirror=$(sed -n 's/^URIs: *//p' /etc/apt/sources.list.d/debian.sources 2>/dev/null | head -n1)
mirror="${mirror:-http://deb.debian.org/debian}"
ok=1
step "Debian $suite root (mmdebstrap minbase + git)" \
  mmdebstrap --quiet --variant=minbase --include=git,ca-certificates "$suite" "$root" "$mirror" || ok=0
if ((ok)); then
  step "clean clone of HEAD" git clone --quiet --no-local "$src" "$root/root/tdh-vision" || ok=0
fi
if ((ok)); then
  cp /etc/resolv.conf "$root/etc/resolv.conf"
  mount -t proc proc "$root/proc" && mounted+=("$root/proc")
  mount -t sysfs sys "$root/sys" && mounted+=("$root/sys")
  mount --rbind /dev "$root/dev" && mounted+=("$root/dev")
  mount -t tmpfs -o mode=1777 tmpfs "$root/dev/shm" && mounted+=("$root/dev/shm")
  mount -t tmpfs -o mode=1777 tmpfs "$root/tmp" && mounted+=("$root/tmp")
  in_root() { chroot "$root" /usr/bin/env -i HOME=/root TERM=dumb LANG=C.UTF-8 \
    PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin bash -c "cd /root/tdh-vision && $1"; }
  if ((demo)); then
    step "scripts/demo.sh (the main job)" in_root scripts/demo.sh || ok=0
  fi
  step "scripts/test.sh (every test)" in_root scripts/test.sh || ok=0
  # The module check: a package installed, its module gone; install-deps
  # must name it within seconds instead of a test failing deep in the run.
  mod=/usr/lib/python3/dist-packages/serial_asyncio
  if [[ -d $root$mod ]]; then
    mv "$root$mod" "$root$mod.away"
    step "install-deps.sh names a removed module" in_root \
      "out=\$(scripts/install-deps.sh 2>&1); rc=\$?; echo \"\$out\"; [[ \$rc -ne 0 ]] && grep -q \"'serial_asyncio'\" <<<\"\$out\"" || ok=0
    mv "$root$mod.away" "$root$mod"
  fi
fi
summary | tee -a "$log"
((ok))
