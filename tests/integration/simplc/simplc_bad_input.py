#!/usr/bin/python3
"""Bad input to tdh-simplc gives a clear error and exit code, never a hang:
an invalid scenario (exit 2, names the file and key), a malformed --vision URL
(exit 2, also can: without an interface), --hang-pipe beside the trip-out
(exit 2), and an unreachable vision box (exit 1
within the connect timeout, on Modbus TCP and on a CAN interface that is not there)."""
import argparse
import os
import subprocess
import sys
import time


def fail(msg):
    print("FAIL:", msg)
    sys.exit(1)


def run(args, timeout_s):
    t0 = time.time()
    try:
        p = subprocess.run(args, capture_output=True, text=True, timeout=timeout_s)
    except subprocess.TimeoutExpired:
        fail("hung: %s" % " ".join(args))
    return p.returncode, p.stdout + p.stderr, time.time() - t0


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--simplc", required=True)
    ap.add_argument("--port", type=int, required=True)
    ap.add_argument("--workdir", required=True)
    a = ap.parse_args()
    os.makedirs(a.workdir, exist_ok=True)

    bad = os.path.join(a.workdir, "bad.yaml")
    with open(bad, "w") as f:
        f.write("name: bad\npipes:\n  diameter_m: -0.073\n")
    rc, out, _ = run([a.simplc, "--scenario", bad, "--program", "idle"], 10)
    if rc != 2 or "pipes.diameter_m" not in out or bad not in out:
        fail("invalid scenario: rc %d, output:\n%s" % (rc, out))

    rc, out, _ = run([a.simplc, "--scenario", "config/scenarios/default.yaml", "--vision", "tcp://127.0.0.1"], 10)
    if rc != 2 or "PORT" not in out:
        fail("bad URL: rc %d, output:\n%s" % (rc, out))

    rc, out, _ = run([a.simplc, "--scenario", "config/scenarios/default.yaml", "--program", "tripout"
                      , "--vision", "tcp://127.0.0.1:%d" % a.port], 10)
    if rc != 1 or "cannot reach the vision box" not in out:
        fail("unreachable box: rc %d, output:\n%s" % (rc, out))

    # CAN: a missing interface name is bad input; an interface that does not
    # exist (or a kernel without CAN, as on the test hosts) is an unreachable box.
    rc, out, _ = run([a.simplc, "--scenario", "config/scenarios/default.yaml", "--vision", "can:"], 10)
    if rc != 2 or "missing CAN interface" not in out:
        fail("bad CAN URL: rc %d, output:\n%s" % (rc, out))
    rc, out, took = run([a.simplc, "--scenario", "config/scenarios/default.yaml", "--program", "tripout",
                         "--vision", "can:tdhnone0"], 10)
    if rc != 1 or "tdhnone0" not in out or took > 5.0:
        fail("unreachable CAN interface: rc %d after %.1f s, output:\n%s" % (rc, took, out))

    rc, out, _ = run([a.simplc, "--scenario", "config/scenarios/default.yaml", "--program", "dance"], 10)
    if rc != 2:
        fail("unknown program: rc %d, output:\n%s" % (rc, out))

    # --hang-pipe is for the still programs: the trip-out presents its own pipes.
    rc, out, _ = run([a.simplc, "--scenario", "config/scenarios/default.yaml", "--program", "tripout", "--hang-pipe",
                      "--vision", "tcp://127.0.0.1:%d" % a.port], 10)
    if rc != 2 or "--hang-pipe" not in out or "tripout" not in out:
        fail("--hang-pipe with the trip-out: rc %d, output:\n%s" % (rc, out))
    print("PASS")


if __name__ == "__main__":
    main()
