"""Who may write, with a real peer: tdh-vision link-test serving Modbus TCP
on 127.0.0.1:15045 with write_clients [127.0.0.1], read_clients [127.0.0.2]
and max_clients_per_address 2, and pymodbus clients that bind their source
address (all of 127/8 is local):
  127.0.0.2  may read; its FC06 and FC16 get exception 01 and change nothing,
             and are counted in modbus_writes_refused;
  127.0.0.1  (the PLC) writes as before; tdh-regs write too;
  127.0.0.4  in neither list: closed as it connects;
  a third connection from 127.0.0.2 is closed (two per address).
The refusals are in the log with the client's address."""
import os
import subprocess
import tempfile
import time

import yaml
from pymodbus.client import ModbusTcpClient

import peers_common as pc

PORT = 15045


def wait_for(cond, timeout_s):
    """The server publishes its counters within its 100 ms wake-up."""
    deadline = time.time() + timeout_s
    while time.time() < deadline and not cond():
        time.sleep(0.05)


def cannot_read(c):
    """True when the server closed this client's connection: no reply to a read."""
    if c is None:
        return True
    try:
        return c.read_input_registers(0, 1, slave=1).isError()
    except Exception:  # pymodbus raises ConnectionException on a closed socket
        return True


def client(source):
    c = ModbusTcpClient("127.0.0.1", port=PORT, source_address=(source, 0), timeout=2, retries=0)
    return c if c.connect() else None


def main():
    entries = pc.map_entries()
    work = tempfile.mkdtemp(prefix="tdh-access-")
    cfg = yaml.safe_load(open(pc.CONFIG))
    cfg["plc_contract"]["register_map"] = pc.MAP
    cfg["modbus_tcp"].update({"write_clients": ["127.0.0.1"], "read_clients": ["127.0.0.2"],
                              "max_clients_per_address": 2})
    cfg["modbus_rtu"]["enabled"] = False
    path = os.path.join(work, "vision.yaml")
    yaml.safe_dump(cfg, open(path, "w"))
    proc, _ = pc.start_link_test(["--tcp-port", str(PORT), "--bind", "127.0.0.1"], config=path)
    try:
        pc.wait_port(PORT)
        hb = entries["plc_heartbeat"]["address"]
        gh = entries["gripper_height"]["address"]
        cmd = entries["command"]["address"]
        nhold = max(e["address"] + e["registers"] for e in entries.values() if e["block"] == "holding")
        plc = client("127.0.0.1")
        pc.check(plc is not None, "pymodbus from 127.0.0.1 connects")
        pc.check(not plc.write_register(hb, 7, slave=1).isError(), "the PLC (127.0.0.1) writes the heartbeat")
        before = plc.read_holding_registers(0, nhold, slave=1).registers

        hmi = client("127.0.0.2")
        pc.check(hmi is not None, "pymodbus from 127.0.0.2 connects")
        rr = hmi.read_input_registers(0, 4, slave=1)
        pc.check(not rr.isError() and len(rr.registers) == 4, "127.0.0.2 reads the input block")
        rr = hmi.write_register(hb, 99, slave=1)
        pc.check(rr.isError() and rr.exception_code == 1, "FC06 from 127.0.0.2 -> exception 01")
        rr = hmi.write_registers(cmd, [1, 77, 0, 0], slave=1)
        pc.check(rr.isError() and rr.exception_code == 1, "FC16 (CALIB_START) from 127.0.0.2 -> exception 01")
        rr = hmi.write_registers(gh, [0, 7770], slave=1)
        pc.check(rr.isError() and rr.exception_code == 1, "FC16 (gripper_height) from 127.0.0.2 -> exception 01")
        after = plc.read_holding_registers(0, nhold, slave=1).registers
        pc.check(after == before, "the refused writes changed no holding register")
        rr = hmi.read_holding_registers(0, nhold, slave=1)
        pc.check(not rr.isError() and rr.registers == before, "127.0.0.2 still reads the holding block (FC03)")

        # The box counts them where the PLC reads: input register modbus_writes_refused.
        wr = entries["modbus_writes_refused"]["address"]
        cr = entries["modbus_connections_refused"]["address"]
        wait_for(lambda: plc.read_input_registers(wr, 1, slave=1).registers == [3], 2.0)
        pc.check(plc.read_input_registers(wr, 1, slave=1).registers == [3], "modbus_writes_refused = 3")

        # tdh-regs from 127.0.0.1 writes through the same server.
        out = subprocess.run([pc.TDH_REGS, "write", "--map", pc.MAP, "--tcp", f"127.0.0.1:{PORT}", "plc_heartbeat", "8"],
                             capture_output=True, text=True, timeout=20)
        pc.check(out.returncode == 0, "tdh-regs write from 127.0.0.1 is accepted")

        # Neither list: closed at connect. A third from one address: closed too.
        stranger = client("127.0.0.4")
        pc.check(cannot_read(stranger),
                 "127.0.0.4 (in neither list) cannot read")
        second = client("127.0.0.2")
        third = client("127.0.0.2")
        pc.check(not cannot_read(second),
                 "a second connection from 127.0.0.2 is served")
        pc.check(cannot_read(third),
                 "a third connection from 127.0.0.2 is refused (max_clients_per_address 2)")
        wait_for(lambda: plc.read_input_registers(cr, 1, slave=1).registers == [2], 2.0)
        pc.check(plc.read_input_registers(cr, 1, slave=1).registers == [2], "modbus_connections_refused = 2")
        for c in (plc, hmi, stranger, second, third):
            if c:
                c.close()
    finally:
        pc.stop(proc)
    logtext = proc.stdout.read()
    pc.check("refused write from 127.0.0.2: FC06 at 0, exception 01: not in modbus_tcp.write_clients (127.0.0.1)"
             in logtext, "the first refused write is logged with the client's address")
    pc.check(logtext.count("refused write from 127.0.0.2") == 1,
             "the next ones are summed, not logged one by one")
    pc.check("refused connection from 127.0.0.4" in logtext, "the refused connection is logged with its address")


if __name__ == "__main__":
    main()
