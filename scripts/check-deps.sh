#!/usr/bin/env bash
# Checks that what the build, the demo and the tests use is really there:
# Python modules importable by /usr/bin/python3, programs on PATH that run,
# pkg-config modules and files. The list is scripts/deps-check.txt (format
# at its top); another list may be given as the first argument.
# Prints one line per missing piece, naming it and its Debian package, and
# exits 1 if anything is missing; silent and 0 when all is there.
set -uo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
list="${1:-$here/deps-check.txt}"
if [[ ! -r $list ]]; then
  echo "check-deps: $list: cannot read the list" >&2
  exit 2
fi
python=/usr/bin/python3
missing=0
lineno=0
report() {
  echo "check-deps: MISSING $1 (Debian package $2): $3" >&2
  missing=$((missing + 1))
}
while IFS= read -r line || [[ -n $line ]]; do
  lineno=$((lineno + 1))
  line="${line%%#*}"
  read -r -a f <<<"$line"
  ((${#f[@]} == 0)) && continue
  if ((${#f[@]} < 3)); then
    echo "check-deps: $list:$lineno: expected KIND NAME PACKAGE [ARGS...], got '$line'" >&2
    exit 2
  fi
  kind="${f[0]}" name="${f[1]}" pkg="${f[2]}"
  case "$kind" in
    python)
      if [[ ! -x $python ]]; then
        report "$python" python3 "not installed"
      elif ! err=$("$python" -c "import $name" 2>&1); then
        report "Python module '$name'" "$pkg" "$(tail -n1 <<<"$err")"
      fi ;;
    program)
      if ! command -v "$name" >/dev/null 2>&1; then
        report "program '$name'" "$pkg" "not on PATH"
      elif ((${#f[@]} > 3)) && ! out=$(timeout 20 "$name" "${f[@]:3}" </dev/null 2>&1); then
        report "program '$name'" "$pkg" "'$name ${f[*]:3}' failed: $(tail -n1 <<<"$out")"
      fi ;;
    pkgconfig)
      if ! pkg-config --exists "$name" 2>/dev/null; then
        report "pkg-config module '$name'" "$pkg" "pkg-config does not know it"
      fi ;;
    file)
      [[ -e $name ]] || report "file '$name'" "$pkg" "does not exist" ;;
    *)
      echo "check-deps: $list:$lineno: unknown kind '$kind' (python, program, pkgconfig, file)" >&2
      exit 2 ;;
  esac
done <"$list"
if ((missing)); then
  echo "check-deps: $missing missing; install the named packages (scripts/install-deps.sh) or repair them" >&2
  exit 1
fi
exit 0
