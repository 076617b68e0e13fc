"""`tdh-vision run` living headless, as a real process over Modbus TCP:
starts with no model (not calibrated, no results, online), follows the PLC
heartbeat (plc_link_ok up, then down when it stops), refuses a calibration
decision with nothing to decide, rejects a bad config with exit 2 naming the
key, and stops cleanly within 1 s of SIGTERM."""
import os
import subprocess
import tempfile
import time

import yaml

from service_common import (TDH_VISION, check, fail, read, start_service, status_bits, stop, wait_port, write,
                            write_config)

PORT = 15410


def main():
    work = tempfile.mkdtemp(prefix="tdh-service-")
    # A bad key is refused at start, with the file and the key named.
    bad = write_config(work, PORT, filter={"lead_s": 5.0})
    r = subprocess.run([TDH_VISION, "run", "--config", bad], capture_output=True, text=True, timeout=20)
    check(r.returncode == 2, f"bad config: exit 2 (got {r.returncode})")
    check("filter.lead_s" in r.stderr, "bad config: the message names filter.lead_s")
    # A section given as a value or a list, and a misspelt top-level key: each
    # stops `run` and `link-test` with exit 2 naming the file and the key
    # (they used to start on the built-in defaults).
    for key, value, what in (("modbus_rtu", True, "modbus_rtu: expected a mapping"),
                             ("logging", "debug", "logging: expected a mapping"),
                             ("health", [1, 2], "health: expected a mapping"),
                             ("modbus_tpc", {"port": 16301}, "modbus_tpc: unknown key")):
        with open(write_config(work, PORT)) as f:
            doc = yaml.safe_load(f)
        doc[key] = value
        path = os.path.join(work, f"bad-{key}.yaml")
        with open(path, "w") as f:
            yaml.safe_dump(doc, f)
        for sub in ("run", "link-test"):
            r = subprocess.run([TDH_VISION, sub, "--config", path, "--duration", "1"] if sub == "link-test" else
                               [TDH_VISION, sub, "--config", path], capture_output=True, text=True, timeout=20)
            check(r.returncode == 2, f"{sub} with {key}: {value!r}: exit 2 (got {r.returncode})")
            check(path in r.stderr and what in r.stderr, f"{sub}: the message names the file and '{what}' "
                                                         f"(got {r.stderr.strip()!r})")

    cfg = write_config(work, PORT, plc_contract={}, camera={"shm": {"name": f"/tdh_headless_{PORT}"}})
    proc = start_service(cfg, os.path.join(work, "service.log"))
    try:
        if not wait_port(PORT):
            fail("the service does not serve Modbus TCP on %d" % PORT)
        time.sleep(0.3)
        bits = status_bits(PORT)
        check(bits["online"], "online")
        check(not bits["calibrated"], "no model: not calibrated")
        check(not bits["results_valid"], "no model: no valid results")
        check(not bits["plc_link_ok"], "no heartbeat yet: plc link not ok")
        check(read(PORT, "fault_code")["fault_code"]["raw"] in (3, 4, 6), "fault code says what is missing")

        # The PLC heartbeat brings the link up.
        for k in range(1, 8):
            write(PORT, "plc_heartbeat", k)
            t_stop = time.time()  # the last change has arrived once tdh-regs returns
            time.sleep(0.1)
        check(status_bits(PORT)["plc_link_ok"], "heartbeat changing: plc_link_ok")
        # ... and its loss takes it down (handshake timeout 1 s after the last change).
        while status_bits(PORT)["plc_link_ok"]:
            if time.time() - t_stop > 3.0:
                fail("plc_link_ok still set 3 s after the heartbeat stopped")
            time.sleep(0.05)
        lost_after = time.time() - t_stop
        check(0.8 < lost_after < 2.0, f"plc_link_ok dropped {lost_after:.2f} s after the last heartbeat")
        check(not status_bits(PORT)["results_valid"], "link lost: results not valid")

        # ACCEPT with no calibration awaiting a decision is refused, the loop goes on.
        for k in range(10, 14):
            write(PORT, "plc_heartbeat", k)
            time.sleep(0.1)
        write(PORT, "command", "CALIB_ACCEPT")
        write(PORT, "command_seq", 7)
        time.sleep(0.3)
        ack = read(PORT, "cmd_ack_seq", "cmd_state", "cmd_error")
        check(ack["cmd_ack_seq"]["raw"] == 7, "command acknowledged with its sequence number")
        check(ack["cmd_state"]["enum"] == "REFUSED", "CALIB_ACCEPT without a pending model: refused")
        check(ack["cmd_error"]["enum"] == "NOT_ALLOWED_NOW", "... because it is not allowed now")
        check(status_bits(PORT)["online"], "still online after a refused command")

        # SIGTERM: a clean stop within 1 s.
        t0 = time.time()
        proc.send_signal(15)
        rc = proc.wait(timeout=5)
        dt = time.time() - t0
        check(rc == 0, f"SIGTERM: exit status 0 (got {rc})")
        check(dt < 1.0, f"SIGTERM: stopped in {dt:.3f} s")
    finally:
        stop(proc)
    with open(os.path.join(work, "service.log")) as f:
        log = f.read()
    check("not calibrated" in log, "the log says the box is not calibrated")
    check(log.count("plc link: yes") == 2, "one log line per link state change")


if __name__ == "__main__":
    main()
