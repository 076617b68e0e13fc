#!/bin/sh
# Runs a host program inside the test VM: chroot into /host, where init.sh
# mounted the host's /usr and the project's trees read-only over 9p (writable
# /tmp and /dev/shm are the VM's own). The network namespace is the VM's, so
# vcan0 and vcan1 are there. Usage (manifest entry):
#   NAME .../tests/vm/host_run.sh PROGRAM [ARGS...]
# PROGRAM and ARGS are host paths.
[ -n "${TDH_HOST_ROOT:-}" ] || { echo "host_run: no host directories in this VM (see run_vm_tests.sh)" >&2; exit 1; }
exec chroot "$TDH_HOST_ROOT" /usr/bin/env -i PATH=/usr/local/bin:/usr/bin:/usr/sbin:/bin:/sbin HOME=/tmp TMPDIR=/tmp \
  TDH_IN_VM=1 LANG=C.UTF-8 PYTHONDONTWRITEBYTECODE=1 "$@"
