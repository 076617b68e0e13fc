"""`tdh-regs watch` in a real terminal (tmux): the live table shows the
published values with their units, redrawn in place."""
import subprocess
import sys
import time

import peers_common as pc

PORT = int(sys.argv[1]) if len(sys.argv) > 1 else 15041


def capture(session):
    return subprocess.run(["tmux", "capture-pane", "-p", "-t", session], capture_output=True, text=True).stdout


def main():
    proc, snap = pc.start_link_test(["--tcp-port", str(PORT), "--bind", "127.0.0.1"])
    session = "tdh-watch-%d" % PORT
    try:
        pc.wait_port(PORT)
        cmd = "%s watch --map %s --tcp 127.0.0.1:%d --interval 0.2" % (pc.TDH_REGS, pc.MAP, PORT)
        subprocess.run(["tmux", "new-session", "-d", "-s", session, "-x", "160", "-y", "60", cmd], check=True)
        screen = ""
        deadline = time.time() + 10
        while time.time() < deadline:
            time.sleep(0.3)
            screen = capture(session)
            if "grab_x" in screen and "link ok" in screen:
                break
        print(screen)
        rows = {}
        for line in screen.splitlines():
            parts = line.split()
            if len(parts) >= 3:
                rows[parts[0]] = parts
        pc.check("grab_x" in rows, "the table has a grab_x row")
        x = snap["values"]["grab_x"]
        pc.check(rows["grab_x"][1] == repr(x) and rows["grab_x"][2] == "m",
                 "grab_x shows the published %r m" % x)
        pc.check(rows["setpoint_theta1"][1] == repr(snap["values"]["setpoint_theta1"]) and rows["setpoint_theta1"][2] == "rad",
                 "setpoint_theta1 shows the published value in rad")
        pc.check(rows["fault_code"][1] == "NONE", "fault_code shows its enum name")
        pc.check(screen.count("tdh-regs watch") == 1, "the table is redrawn in place (one header on screen)")
    finally:
        subprocess.run(["tmux", "kill-session", "-t", session], capture_output=True)
        pc.stop(proc)
    print("1 passed, 0 failed")


if __name__ == "__main__":
    main()
