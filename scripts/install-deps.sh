#!/usr/bin/env bash
# Installs the Debian packages in scripts/debian-packages.txt that are missing,
# then checks with scripts/check-deps.sh that what the build and the tests use
# really works (Python modules import, programs run): a missing piece fails
# here in seconds, with its name and its package, not deep in a test run.
# Idempotent and quiet when everything is already there.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
mapfile -t wanted < <(grep -v '^\s*#' "$here/debian-packages.txt" | sed 's/\s*$//' | grep -v '^$')
missing=()
for pkg in "${wanted[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$pkg")
  fi
done
if ((${#missing[@]} > 0)); then
  echo "install-deps: installing ${missing[*]}" >&2
  sudo_cmd=()
  if [[ $(id -u) -ne 0 ]]; then sudo_cmd=(sudo); fi
  export DEBIAN_FRONTEND=noninteractive
  "${sudo_cmd[@]}" apt-get -o DPkg::Lock::Timeout=600 update -qq
  # Without Recommends, so the list above is the whole truth of what we need.
  "${sudo_cmd[@]}" apt-get -o DPkg::Lock::Timeout=600 install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi
if ! "$here/check-deps.sh"; then
  echo "install-deps: the packages are installed but the pieces named above do not work" >&2
  exit 1
fi
