#!/usr/bin/env bash
# scripts/check-deps.sh against lists with pieces that exist and pieces that
# do not: it must pass the real ones silently, name every missing one with its
# Debian package, exit 1 for missing pieces and 2 for a malformed list.
set -uo pipefail
check="$1"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
fails=0
expect() {  # expect DESCRIPTION CONDITION...
  local what="$1"; shift
  if "$@"; then echo "ok   $what"; else echo "FAIL $what"; fails=$((fails + 1)); fi
}

cat >"$tmp/present.txt" <<'L'
# comments and blank lines are skipped

python    json                 python3
program   sh                   dash
program   true                 coreutils   --version
file      /bin/sh              dash
L
out=$("$check" "$tmp/present.txt" 2>&1); rc=$?
expect "a list of present pieces passes (rc $rc)" test "$rc" -eq 0
expect "and says nothing" test -z "$out"

cat >"$tmp/missing.txt" <<'L'
python    json                          python3
python    tdh_no_such_module_x          python3-tdh-x
program   tdh-no-such-program           tdh-prog-pkg
program   false                         coreutils    --version-that-fails
pkgconfig tdh-no-such-pc                libtdh-pc-dev
file      /nonexistent/tdh/header.h     libtdh-h-dev
L
out=$("$check" "$tmp/missing.txt" 2>&1); rc=$?
expect "missing pieces exit 1 (rc $rc)" test "$rc" -eq 1
for needle in "Python module 'tdh_no_such_module_x' (Debian package python3-tdh-x)" \
    "No module named 'tdh_no_such_module_x'" \
    "program 'tdh-no-such-program' (Debian package tdh-prog-pkg): not on PATH" \
    "program 'false' (Debian package coreutils)" \
    "pkg-config module 'tdh-no-such-pc' (Debian package libtdh-pc-dev)" \
    "file '/nonexistent/tdh/header.h' (Debian package libtdh-h-dev)" \
    "5 missing"; do
  expect "names: $needle" grep -qF "$needle" <<<"$out"
done
expect "a present module is not reported" bash -c "! grep -q \"'json'\" <<<\"\$1\"" _ "$out"

printf 'python onlyname\n' >"$tmp/bad.txt"
out=$("$check" "$tmp/bad.txt" 2>&1); rc=$?
expect "a malformed line exits 2 (rc $rc)" test "$rc" -eq 2
expect "and names the file and line" grep -qF "$tmp/bad.txt:1:" <<<"$out"
printf 'widget foo bar\n' >"$tmp/kind.txt"
out=$("$check" "$tmp/kind.txt" 2>&1); rc=$?
expect "an unknown kind exits 2 naming it" bash -c "[[ $rc -eq 2 ]] && grep -qF \"unknown kind 'widget'\" <<<\"\$1\"" _ "$out"
out=$("$check" "$tmp/none.txt" 2>&1); rc=$?
expect "an unreadable list exits 2 naming it" bash -c "[[ $rc -eq 2 ]] && grep -qF \"$tmp/none.txt\" <<<\"\$1\"" _ "$out"

if ((fails)); then echo "$fails failed"; exit 1; fi
echo "all passed"
