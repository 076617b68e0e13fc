"""`tdh-regs watch` in a real terminal (tmux) 100 columns wide: the live table
shows the published values at their resolution with their units, redrawn in
place; no line wraps and every column stays where the header puts it (the
status word is a fixed-width flag string with its legend); a value that
changes is highlighted on the terminal and not when piped; --log writes one
CSV row per refresh; --bit-rows gives one row per bit."""
import csv
import os
import re
import subprocess
import sys
import tempfile
import time

import peers_common as pc

PORT = int(sys.argv[1]) if len(sys.argv) > 1 else 15041
WIDTH = 100


def tmux(*args):
    return subprocess.run(["tmux", *args], capture_output=True, text=True).stdout


def regs_write(name, value):
    r = subprocess.run([pc.TDH_REGS, "write", "--map", pc.MAP, "--tcp", "127.0.0.1:%d" % PORT, name, str(value)],
                       capture_output=True, text=True, timeout=10)
    pc.check(r.returncode == 0, "tdh-regs write %s %s" % (name, value))


def main():
    entries = pc.map_entries()
    proc, snap = pc.start_link_test(["--tcp-port", str(PORT), "--bind", "127.0.0.1"])
    session = "tdh-watch-%d-%d" % (PORT, os.getpid())
    work = tempfile.mkdtemp(prefix="tdh-watch-")
    log = os.path.join(work, "watch.csv")
    try:
        pc.wait_port(PORT)
        # One row per bit on request (before any PLC heartbeat sets plc_link_ok).
        bits = pc.status_bits()
        code = int(snap["values"]["status"])
        r = subprocess.run([pc.TDH_REGS, "watch", "--map", pc.MAP, "--tcp", "127.0.0.1:%d" % PORT, "--count", "1",
                            "--bit-rows", "status"], capture_output=True, text=True, timeout=20)
        bit_rows = {l.split()[0]: l.split()[1] for l in r.stdout.splitlines() if l.startswith("  ")}
        pc.check(bit_rows == {n: str(code >> b & 1) for n, b in bits.items()},
                 "--bit-rows: one row per status bit with its state")
        pc.check(max(len(l) for l in r.stdout.splitlines()) <= WIDTH, "--bit-rows fits %d columns" % WIDTH)
        cmd = "%s watch --map %s --tcp 127.0.0.1:%d --interval 0.2 --log %s" % (pc.TDH_REGS, pc.MAP, PORT, log)
        subprocess.run(["tmux", "new-session", "-d", "-s", session, "-x", str(WIDTH), "-y", "100", cmd], check=True)
        screen = ""
        deadline = time.time() + 10
        while time.time() < deadline:
            time.sleep(0.3)
            screen = tmux("capture-pane", "-p", "-t", session)
            if "grab_x" in screen and "link ok" in screen and "status flags:" in screen:
                break
        print(screen)
        # Nothing wraps: joining wrapped lines (-J) gives the same lines, none
        # of them wider than the pane. The screen is redrawn every 0.2 s, so
        # both captures are taken between two identical plain ones.
        for _ in range(50):
            before = tmux("capture-pane", "-p", "-t", session)
            joined = tmux("capture-pane", "-p", "-J", "-t", session)
            after = tmux("capture-pane", "-p", "-t", session)
            if before == after and "status flags:" in before:
                break
        screen = before
        lines = screen.rstrip("\n").splitlines()
        joined = joined.rstrip("\n").splitlines()
        pc.check(joined == lines, "no line of the table wraps at %d columns" % WIDTH)
        pc.check(max(len(l) for l in lines) <= WIDTH, "every line fits %d columns (widest %d)"
                 % (WIDTH, max(len(l) for l in lines)))
        header = next(l for l in lines if l.startswith("name "))
        unit_col, age_end = header.index("unit"), header.index("age_s") + len("age_s")
        rows = {}
        inputs = [n for n, e in entries.items() if e["block"] == "input"]
        for line in lines:
            parts = line.split()
            if not parts or " flags:" in line:
                continue
            name = parts[0]
            if name.endswith(".."):
                # A name longer than its column is cut with "..": it must
                # still name exactly one entry.
                matches = [n for n in inputs if n.startswith(name[:-2]) and len(n) > len(name) - 2]
                name = matches[0] if len(matches) == 1 else name
            if name in entries:
                rows[name] = line
        pc.check(len(rows) == sum(1 for e in entries.values() if e["block"] == "input"),
                 "one row per input entry (%d)" % len(rows))
        # Every row has its unit and age where the header has them.
        for name, line in rows.items():
            unit = entries[name]["unit"] or "-"
            if line[unit_col:unit_col + len(unit)] != unit or line[age_end - 1] == " ":
                pc.fail("the %s row is out of line with the header:\n%s\n%s" % (name, header, line))
        pc.check(True, "every row's unit and age sit under the header")

        def value(name):
            return rows[name][len("name".ljust(21)):unit_col].strip()

        x = snap["values"]["grab_x"]
        pc.check(value("grab_x") == pc.text_at_resolution(entries["grab_x"], x) and len(value("grab_x").split(".")[1]) == 4,
                 "grab_x shows the published %r m at 0.1 mm: %s" % (x, value("grab_x")))
        t1 = snap["values"]["setpoint_theta1"]
        pc.check(value("setpoint_theta1") == pc.text_at_resolution(entries["setpoint_theta1"], t1),
                 "setpoint_theta1 shows %r rad at 1 urad: %s" % (t1, value("setpoint_theta1")))
        pc.check(value("grab_x_f32") == pc.f32_shortest(snap["values"]["grab_x_f32"]),
                 "grab_x_f32 shows the float's shortest text: %s" % value("grab_x_f32"))
        pc.check(value("fault_code") == "NONE", "fault_code shows its enum name")
        bits = pc.status_bits()
        code = int(snap["values"]["status"])
        flags = "".join(("0123456789ABCDEF"[b] if code >> b & 1 else ".") for b in range(max(bits.values()) + 1))
        pc.check(value("status") == flags, "status is the flag string %s" % flags)
        legend = " ".join(l.strip() for l in lines if "flags:" in l or (l.startswith(" ") and "_" in l))
        pc.check(all(("%X %s" % (b, n)) in legend for n, b in bits.items()),
                 "the legend names every status bit with its flag")
        pc.check(screen.count("tdh-regs watch") == 1, "the table is redrawn in place (one header on screen)")

        # A change is shown in reverse video (the PLC heartbeat the box echoes).
        regs_write("plc_heartbeat", 4242)
        hot = ""
        deadline = time.time() + 5
        while time.time() < deadline:
            time.sleep(0.2)
            hot = tmux("capture-pane", "-p", "-e", "-t", session)
            line = next((l for l in hot.splitlines() if l.startswith("plc_heartbeat_echo")), "")
            if "4242" in line and "\x1b[7m" in line:
                break
        line = next((l for l in hot.splitlines() if l.startswith("plc_heartbeat_echo")), "")
        pc.check("4242" in line and "\x1b[7m" in line, "the changed plc_heartbeat_echo is highlighted: %r" % line)
        others = [l for l in hot.splitlines() if l.startswith("grab_x ")]
        pc.check(others and "\x1b[7m" not in others[0], "an unchanged value is not highlighted")
        time.sleep(0.5)
    finally:
        tmux("kill-session", "-t", session)

    try:
        with open(log) as f:
            rows = list(csv.reader(f))
        head = rows[0]
        pc.check(head[:3] == ["time_utc", "t_s", "link"] and "grab_x [m]" in head and "status.online" in head,
                 "the log's header: time, link, one column per entry (with unit) and per status bit")
        pc.check(len(rows) >= 6 and all(len(r) == len(head) for r in rows[1:]),
                 "the log has one complete row per refresh (%d rows)" % (len(rows) - 1))
        gx = head.index("grab_x [m]")
        pc.check(all(r[gx] == pc.text_at_resolution(entries["grab_x"], x) for r in rows[1:]),
                 "the log's grab_x is at its resolution in every row")
        pc.check(all(re.match(r"^\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\.\d{3}Z$", r[0]) for r in rows[1:]),
                 "each row is stamped with its UTC time")
        t = [float(r[1]) for r in rows[1:]]
        pc.check(all(b > a for a, b in zip(t, t[1:])), "the rows follow each other in time")
        echo = head.index("plc_heartbeat_echo")
        pc.check(rows[-1][echo] == "4242", "the log recorded the heartbeat change")

        # Piped: successive tables, no escape codes at all.
        r = subprocess.run([pc.TDH_REGS, "watch", "--map", pc.MAP, "--tcp", "127.0.0.1:%d" % PORT, "--interval", "0.1",
                            "--count", "3"], capture_output=True, timeout=20)
        pc.check(r.returncode == 0 and b"\x1b" not in r.stdout, "piped, the watch writes no escape codes")
        pc.check(r.stdout.count(b"tdh-regs watch") == 3, "piped, three refreshes print three tables")
    finally:
        pc.stop(proc)
    print("1 passed, 0 failed")


if __name__ == "__main__":
    main()
