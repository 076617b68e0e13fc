#!/bin/sh
# The sweeps set (README.md here): generate every sweep pattern, arm error and
# seed, solve each with tdh-calib (dlt, sdlt, refined with and without the arm
# term, auto) and print the tables of each candidate's error on the true
# positions over the oracle's. 7-18 minutes on two cores (two runs, the
# second on a quieter machine).
#   tests/independent/sweeps/measure.sh [--calib BIN] [--work DIR]
set -eu
HERE=$(cd "$(dirname "$0")" && pwd)
while [ $# -gt 0 ]; do
  case "$1" in
    --calib) TDH_CALIB=$2; shift 2 ;;
    --work) SWEEPS_WORK=$2; shift 2 ;;
    *) echo "usage: $0 [--calib BIN] [--work DIR]" >&2; exit 2 ;;
  esac
done
export SWEEPS_WORK=${SWEEPS_WORK:-$(mktemp -d /tmp/tdh-sweeps-XXXXXX)}
export TDH_CALIB=${TDH_CALIB:-$HERE/../../../build/release/app/tdh-calib/tdh-calib}
[ -x "$TDH_CALIB" ] || { echo "$0: $TDH_CALIB: not built" >&2; exit 2; }
cd "$HERE"
/usr/bin/python3 gen.py --seeds 1 2 3 --patterns waypoints raster_d2 spiral --shapes none sag sag_linear drop twist backlash kinematic combo >/dev/null
for p in waypoints raster_d2 spiral; do
  /usr/bin/python3 run.py "$p" >/dev/null
  /usr/bin/python3 run.py "$p" sag_linear >/dev/null
done
/usr/bin/python3 tables_by_shape.py
cat "$SWEEPS_WORK/tables.md"
echo "set and solve logs in $SWEEPS_WORK"
