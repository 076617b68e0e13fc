"""link-test on Modbus TCP against real peers: mbpoll, pymodbus (3.0 API)
and tdh-regs read the input block and decode exactly what was published;
the joint set-points are the inverse kinematics of the published grab point
with the config's robot geometry (checked by an independent IK and forward
kinematics here), and a grab point out of reach is flagged, with no
set-points; exception codes; garbage on one connection leaves another
client served; a command is acknowledged with its sequence number."""
import json
import math
import os
import socket
import subprocess
import sys
import time

from pymodbus.client import ModbusTcpClient

import peers_common as pc

PORT = int(sys.argv[1]) if len(sys.argv) > 1 else 15040
GEOMETRY_PORT = PORT + 2  # 15042: another robot geometry
REACH_PORT = PORT + 3     # 15043: a grab point out of reach
INVALID_I32 = [0x8000, 0x0000]


def custom_geometry_config(d):
    """config/vision.yaml with another robot (a3 0.8 m, grab theta3 -70 deg):
    with theta3 != -90 deg the IK differs from any polar stand-in in theta1
    as well as in d2."""
    import yaml
    with open(pc.CONFIG) as f:
        cfg = yaml.safe_load(f)
    cfg["plc_contract"]["register_map"] = pc.MAP
    cfg["robot"] = {"a3_m": 0.8, "theta3_grab_deg": -70.0,
                    "limits": {"theta1_deg": [-90.0, 90.0], "d2_m": [0.3, 1.4], "theta3_deg": [-180.0, 0.0]}}
    path = os.path.join(d, "vision.yaml")
    with open(path, "w") as f:
        yaml.safe_dump(cfg, f)
    return path


def read_block(port, n):
    c = ModbusTcpClient("127.0.0.1", port=port)
    pc.check(c.connect(), "pymodbus connects to 127.0.0.1:%d" % port)
    rr = c.read_input_registers(0, n, slave=1)
    c.close()
    if rr.isError():
        pc.fail("reading the input block of 127.0.0.1:%d failed: %s" % (port, rr))
    return rr.registers


def check_kinematics(entries, bits):
    """link-test with another geometry, and with its grab point out of reach."""
    import tempfile
    d = tempfile.mkdtemp(prefix="tdh-ik-")
    cfg = custom_geometry_config(d)
    proc, snap = pc.start_link_test(["--tcp-port", str(GEOMETRY_PORT), "--bind", "127.0.0.1"], config=cfg)
    try:
        pc.wait_port(GEOMETRY_PORT)
        words = read_block(GEOMETRY_PORT, len(snap["input_words"]))
        pc.check(words == snap["input_words"], "a3 0.8 m: pymodbus reads exactly the published block")
        robot = pc.robot_of(cfg)
        t1, d2, t3 = pc.check_setpoints(entries, words, robot, "a3 0.8 m, theta3 -70 deg")
        pc.check(abs(t3 - math.radians(-70.0)) < 1e-6, "setpoint_theta3 is the configured grab theta3")
        x, y = pc.decode(entries["grab_x"], words), pc.decode(entries["grab_y"], words)
        pc.check(abs(t1 - math.atan2(-x, y)) > 0.1 and abs(d2 - math.hypot(x, y)) > 0.1,
                 "the set-points are not the polar coordinates of the grab point")
        pc.check(words[0] & (1 << bits["target_in_reach"]) and words[0] & (1 << bits["results_valid"]),
                 "target_in_reach and results_valid are set for a reachable grab point")
    finally:
        pc.stop(proc)

    # Centre 3 m ahead: d2 would be about 1.86 m, beyond its 1.4 m limit.
    proc, snap = pc.start_link_test(["--tcp-port", str(REACH_PORT), "--bind", "127.0.0.1",
                                     "--scene-centre", "0,3.0"])
    try:
        pc.wait_port(REACH_PORT)
        words = read_block(REACH_PORT, len(snap["input_words"]))
        pc.check(words == snap["input_words"], "out of reach: pymodbus reads exactly the published block")
        x, y = pc.decode(entries["grab_x"], words), pc.decode(entries["grab_y"], words)
        pc.check(abs(x - snap["values"]["grab_x"]) < 1e-12 and abs(y - 2.8586) < 1e-3,
                 "the grab point (%.4f, %.4f) m is still published" % (x, y))
        pc.check(pc.inverse(pc.robot_of(pc.CONFIG), x, y) is None, "the independent IK finds it out of reach too")
        pc.check(not words[0] & (1 << bits["target_in_reach"]), "target_in_reach is clear")
        pc.check(not words[0] & (1 << bits["results_valid"]), "results_valid is clear: not a result to act on")
        for name in ("setpoint_theta1", "setpoint_d2", "setpoint_theta3"):
            a = entries[name]["address"]
            if words[a:a + 2] != INVALID_I32 or snap["values"][name] is not None:
                pc.fail("%s of an unreachable point is %s, not the invalid code 0x80000000" % (name, words[a:a + 2]))
        pc.check(True, "the three set-points carry the invalid code 0x80000000")
    finally:
        pc.stop(proc)


def main():
    entries = pc.map_entries()
    proc, snap = pc.start_link_test(["--tcp-port", str(PORT), "--bind", "127.0.0.1"])
    try:
        pc.wait_port(PORT)
        words = snap["input_words"]
        n = len(words)
        # The highest input register in the map + 1 (reserved gaps read 0 inside the block).
        size = max(e["address"] + e["registers"] for e in entries.values() if e["block"] == "input")
        pc.check(n == size, f"input block has {size} registers")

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
            if entries[name]["type"] in ("bits", "enum"):
                want = value
            else:
                want = pc.at_resolution(entries[name], value)
            if regs[name]["value"] != want:
                pc.fail("tdh-regs shows %s = %r, published %r (%r at its resolution)"
                        % (name, regs[name]["value"], value, want))
        pc.check(True, "tdh-regs read --json shows every published value, rounded to its resolution")
        pc.check(regs["status"]["bits"]["online"] and regs["status"]["bits"]["results_valid"],
                 "status bits online and results_valid are set")

        # The set-points are the service's: IK of the grab point with config/vision.yaml's robot.
        bits = pc.status_bits()
        pc.check_setpoints(entries, words, pc.robot_of(pc.CONFIG), "config/vision.yaml robot")
        pc.check(regs["status"]["bits"]["target_in_reach"] and words[0] & (1 << bits["target_in_reach"]),
                 "target_in_reach is set")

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
    check_kinematics(entries, pc.status_bits())
    print("1 passed, 0 failed")


if __name__ == "__main__":
    main()
