#!/bin/sh
# Builds the .deb with CPack (from the already built tree) and checks what an
# engineer on site relies on:
#   - the unit's Documentation= file is in the package, where the unit says;
#   - every file docs/operations.md says the package installs is in it;
#   - the conffiles are listed in the control area and are in the package
#     (an upgrade keeps local edits of vision.yaml and register_map.yaml);
#   - the unit's ExecStart= program and --config file are in the package;
#   - tdh-regs' last place to look for the map is in it.
#     deb_package_test.sh BUILD_DIR SOURCE_DIR WORK_DIR
set -eu
build=$1 src=$2 work=$3
fails=0
ok() { echo "ok: $*"; }
bad() { echo "FAIL: $*"; fails=$((fails + 1)); }

rm -rf "$work"
mkdir -p "$work"
if ! cpack --config "$build/CPackConfig.cmake" -G DEB -B "$work" >"$work/cpack.log" 2>&1; then
  cat "$work/cpack.log"
  echo "FAIL: cpack -G DEB"
  exit 1
fi
deb=$(ls "$work"/*.deb)
ok "cpack built $(basename "$deb")"
dpkg-deb -c "$deb" | awk '{print $6}' | sed 's|^\./|/|; s|/$||' >"$work/files"
dpkg-deb -e "$deb" "$work/control"
has() { grep -qx "$1" "$work/files"; }

unit=/lib/systemd/system/tdh-vision.service
if has "$unit"; then ok "the unit is at $unit"; else bad "no $unit in the package"; fi
dpkg-deb --fsys-tarfile "$deb" | tar -xO ".$unit" >"$work/unit"
cmp -s "$work/unit" "$src/packaging/tdh-vision.service" && ok "the packaged unit is packaging/tdh-vision.service" ||
  bad "the packaged unit differs from packaging/tdh-vision.service"
doc=$(sed -n 's|^Documentation=file://||p' "$work/unit")
if [ -n "$doc" ] && has "$doc"; then ok "Documentation=$doc is in the package"; else bad "Documentation=file://$doc is not in the package"; fi
exe=$(sed -n 's|^ExecStart=\([^ ]*\).*|\1|p' "$work/unit")
has "$exe" && ok "ExecStart=$exe is in the package" || bad "ExecStart=$exe is not in the package"
cfg=$(sed -n 's|^ExecStart=.*--config \([^ ]*\).*|\1|p' "$work/unit")
has "$cfg" && ok "--config $cfg is in the package" || bad "--config $cfg is not in the package"

# The paths the operations guide's install table names.
for p in $(sed -n '/^## 1\. Install/,/^## 2\./p' "$src/docs/operations.md" | grep -o '`/[^` ]*`' | tr -d '`' | sort -u); do
  case "$p" in
    /var/lib/*) continue ;;  # made by postinst, not shipped
  esac
  if has "${p%/}"; then ok "operations.md's $p is in the package"; else bad "operations.md names $p, not in the package"; fi
done

# Conffiles: listed, and shipped.
if [ -f "$work/control/conffiles" ]; then
  n=0
  while read -r f; do
    [ -z "$f" ] && continue
    n=$((n + 1))
    has "$f" && ok "conffile $f is in the package" || bad "conffile $f is listed but not in the package"
  done <"$work/control/conffiles"
  for f in /etc/tdh-vision/vision.yaml /etc/tdh-vision/register_map.yaml; do
    grep -qx "$f" "$work/control/conffiles" && ok "$f is a conffile" || bad "$f is not listed in conffiles"
  done
else
  bad "the package has no conffiles"
fi
has /etc/tdh-vision/register_map.yaml && ok "tdh-regs finds the installed map at /etc/tdh-vision/register_map.yaml" ||
  bad "no /etc/tdh-vision/register_map.yaml for tdh-regs"
for f in postinst prerm; do
  [ -x "$work/control/$f" ] && ok "maintainer script $f" || bad "no executable $f"
done

if [ "$fails" -ne 0 ]; then
  echo "$fails failed"
  exit 1
fi
echo "1 passed, 0 failed"
