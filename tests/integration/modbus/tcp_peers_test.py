"""link-test on Modbus TCP against real peers: mbpoll, pymodbus (3.0 API)
and tdh-regs read the input block and decode exactly what was published;
exception codes; garbage on one connection leaves another client served;
a command is acknowledged with its sequence number."""
import json
import socket
import subprocess
import sys
import time

from pymodbus.client import ModbusTcpClient

import peers_common as pc

PORT = int(sys.argv[1]) if len(sys.argv) > 1 else 15040


def main():
    entries = pc.map_entries()
    proc, snap = pc.start_link_test(["--tcp-port", str(PORT), "--bind", "127.0.0.1"])
    try:
        pc.wait_port(PORT)
        words = snap["input_words"]
        n = len(words)
        pc.check(n == 45, "input block has 45 registers")

        # mbpoll: the raw words, one FC04 of the whole block.
        got = pc.mbpoll_words(["-m", "tcp", "-p", str(PORT), "127.0.0.1"], n)
        pc.check(got == words, "mbpoll reads exactly the published input block")

        # pymodbus: raw words and our independent decoding of every valid entry.
        c = ModbusTcpClient("127.0.0.1", port=PORT)
        pc.check(c.connect(), "pymodbus connects")
        rr = c.read_input_registers(0, n, slave=1)
        pc.check(not rr.isError() and rr.registers == words, "pymodbus reads exactly the published input block")
        decoded = 0
        for name, value in snap["values"].items():
            e = entries[name]
            if value is None or e["type"] in ("bits", "enum"):
                continue
            v = pc.decode(e, rr.registers)
            tol = 1e-6 * abs(value) if e["type"] == "f32" else 1e-9
            if abs(v - value) > tol:
                pc.fail("%s: pymodbus decodes %r, link-test published %r" % (name, v, value))
            decoded += 1
        pc.check(decoded >= 25, "pymodbus decodes %d published values exactly" % decoded)
        pc.check(abs(snap["values"]["grab_x"] - pc.decode(entries["grab_x"], words)) < 1e-12 and
                 snap["values"]["grab_x"] < 0, "grab_x is negative and survives two's complement, high word first")

        # tdh-regs agrees, value for value.
        out = subprocess.run([pc.TDH_REGS, "read", "--json", "--map", pc.MAP, "--tcp", "127.0.0.1:%d" % PORT],
                             capture_output=True, text=True, timeout=20)
        pc.check(out.returncode == 0, "tdh-regs read exits 0")
        regs = {e["name"]: e for e in json.loads(out.stdout)}
        for name, value in snap["values"].items():
            if regs[name]["value"] != value:
                pc.fail("tdh-regs shows %s = %r, published %r" % (name, regs[name]["value"], value))
        pc.check(True, "tdh-regs read --json shows every published value")
        pc.check(regs["status"]["bits"]["online"] and regs["status"]["bits"]["results_valid"],
                 "status bits online and results_valid are set")

        # Exception codes.
        rr = c.read_input_registers(n - 1, 2, slave=1)
        pc.check(rr.isError() and rr.exception_code == 2, "read past the input block -> exception 02")
        rr = c.write_register(entries["holding_map_version"]["address"], 5, slave=1)
        pc.check(rr.isError() and rr.exception_code == 2, "write to read-only holding_map_version -> exception 02")
        rr = c.write_register(40, 1, slave=1)
        pc.check(rr.isError() and rr.exception_code == 2, "write to an unmapped holding register -> exception 02")
        rr = c.write_registers(entries["command_param"]["address"], [0x001E, 0x8480], slave=1)
        pc.check(rr.isError() and rr.exception_code == 3, "command_param 2000000 (range +-1000000) -> exception 03")
        rr = c.read_coils(0, 1, slave=1)
        pc.check(rr.isError() and rr.exception_code == 1, "read coils -> exception 01")

        # tdh-regs write checks the map before sending, and the box enforces it too.
        w = lambda *a: subprocess.run([pc.TDH_REGS, "write", "--map", pc.MAP, "--tcp", "127.0.0.1:%d" % PORT] + list(a),
                                      capture_output=True, text=True, timeout=20)
        pc.check(w("grab_x", "1").returncode == 2, "tdh-regs write of an input entry exits 2")
        pc.check(w("encoder_theta1", "99").returncode == 2, "tdh-regs write out of range exits 2")
        pc.check(w("--no-check", "encoder_theta1", "99").returncode == 2, "the box refuses it too (exception 03, exit 2)")
        pc.check(w("gripper_height", "-0.25").returncode == 0, "tdh-regs write gripper_height exits 0")
        rr = c.read_holding_registers(entries["gripper_height"]["address"], 2, slave=1)
        pc.check(rr.registers == [0xFFFF, 0xF63C], "gripper_height -0.25 m reads back as -2500 (0xFFFFF63C)")

        # Garbage on one raw connection: dropped; the pymodbus client is still served.
        raw = socket.create_connection(("127.0.0.1", PORT))
        raw.sendall(b"\x00\x01\x12\x34\x00\x06garbage")
        raw.settimeout(3)
        closed = raw.recv(64) == b""
        raw.close()
        pc.check(closed, "a connection sending garbage is closed by the box")
        rr = c.read_input_registers(0, n, slave=1)
        pc.check(not rr.isError() and len(rr.registers) == n, "a second client is still served")

        # Handshake: heartbeat brings the link up, then RESET_FAULTS with seq 1 in one FC16.
        for hb in (1, 2):
            c.write_register(entries["plc_heartbeat"]["address"], hb, slave=1)
            time.sleep(0.1)
        rr = c.read_input_registers(0, n, slave=1)
        pc.check(rr.registers[0] & (1 << 10), "plc_link_ok is set after heartbeats")
        c.write_registers(entries["command"]["address"], [6, 1, 0, 0], slave=1)  # command, seq, param (i32)
        deadline = time.time() + 3
        ack = None
        while time.time() < deadline:
            rr = c.read_input_registers(0, n, slave=1)
            r = rr.registers
            if r[entries["cmd_ack_seq"]["address"]] == 1 and r[entries["cmd_state"]["address"]] >= 2:
                ack = r
                break
            time.sleep(0.05)
        pc.check(ack is not None, "the command is acknowledged with seq 1")
        pc.check(ack[entries["cmd_state"]["address"]] == 2 and ack[entries["cmd_ack_command"]["address"]] == 6,
                 "RESET_FAULTS completed")
        pc.check(ack[entries["plc_heartbeat_echo"]["address"]] == 2, "plc_heartbeat_echo shows the last heartbeat")
        c.close()
    finally:
        pc.stop(proc)
    print("1 passed, 0 failed")


if __name__ == "__main__":
    main()
