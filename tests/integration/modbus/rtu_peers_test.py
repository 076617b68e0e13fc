"""link-test as a Modbus RTU server on one end of a socat pseudo-terminal
pair; mbpoll -m rtu and tdh-regs --rtu on the other end read exactly the
published input block."""
import json
import os
import subprocess
import tempfile
import time

import peers_common as pc


def main():
    d = tempfile.mkdtemp(prefix="tdh-rtu-")
    box, plc = os.path.join(d, "box"), os.path.join(d, "plc")
    socat = subprocess.Popen(["socat", "-d", "-d", "pty,raw,echo=0,link=" + box, "pty,raw,echo=0,link=" + plc],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    proc = None
    try:
        deadline = time.time() + 10
        while not (os.path.exists(box) and os.path.exists(plc)) and time.time() < deadline:
            time.sleep(0.05)
        pc.check(os.path.exists(box) and os.path.exists(plc), "socat made the pseudo-terminal pair")
        proc, snap = pc.start_link_test(["--no-tcp", "--rtu", box, "--baud", "38400", "--parity", "E", "--unit", "7"])
        words = snap["input_words"]
        got = pc.mbpoll_words(["-m", "rtu", "-b", "38400", "-P", "even", "-a", "7", "-o", "2", plc], len(words))
        pc.check(got == words, "mbpoll -m rtu reads exactly the published input block (unit 7, 38400 8E1)")
        out = subprocess.run([pc.TDH_REGS, "read", "--json", "--map", pc.MAP, "--rtu", plc, "--baud", "38400",
                              "--parity", "E", "--unit", "7", "grab_x", "setpoint_d2", "status"],
                             capture_output=True, text=True, timeout=20)
        pc.check(out.returncode == 0, "tdh-regs read --rtu exits 0")
        regs = {e["name"]: e for e in json.loads(out.stdout)}
        entries = pc.map_entries()
        pc.check(regs["grab_x"]["value"] == pc.at_resolution(entries["grab_x"], snap["values"]["grab_x"]) and
                 regs["setpoint_d2"]["value"] == pc.at_resolution(entries["setpoint_d2"], snap["values"]["setpoint_d2"]),
                 "tdh-regs over RTU decodes the published grab_x and setpoint_d2")
        # A request for another unit is ignored: the client times out (exit 1).
        out = subprocess.run([pc.TDH_REGS, "read", "--map", pc.MAP, "--rtu", plc, "--baud", "38400", "--parity", "E",
                              "--unit", "8", "--timeout", "0.3", "grab_x"], capture_output=True, text=True, timeout=20)
        pc.check(out.returncode == 1, "a request to unit 8 gets no answer (exit 1)")
        # And the box still answers its own unit afterwards. (libmodbus' RTU
        # server treats the frame after a request for another unit as that
        # unit's reply, as on a multi-drop line; so allow one lost request.)
        ok = False
        for _ in range(2):
            out = subprocess.run([pc.TDH_REGS, "read", "--json", "--map", pc.MAP, "--rtu", plc, "--baud", "38400",
                                  "--parity", "E", "--unit", "7", "--timeout", "0.5", "grab_x"],
                                 capture_output=True, text=True, timeout=20)
            if out.returncode == 0 and json.loads(out.stdout)[0]["value"] == pc.at_resolution(
                    entries["grab_x"], snap["values"]["grab_x"]):
                ok = True
                break
        pc.check(ok, "unit 7 is still served")
    finally:
        if proc:
            pc.stop(proc)
        pc.stop(socat)
    print("1 passed, 0 failed")


if __name__ == "__main__":
    main()
