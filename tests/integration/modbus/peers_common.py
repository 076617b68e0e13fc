"""Shared helpers of the Modbus integration tests: start real processes,
talk to them over 127.0.0.1 only, stop them."""
import json
import os
import socket
import subprocess
import sys
import time

ROOT = os.environ["TDH_SOURCE_DIR"]
TDH_VISION = os.environ["TDH_VISION"]
TDH_REGS = os.environ["TDH_REGS"]
MAP = os.path.join(ROOT, "config", "register_map.yaml")
CONFIG = os.path.join(ROOT, "config", "vision.yaml")


def fail(msg):
    print("FAIL:", msg)
    sys.exit(1)


def check(cond, msg):
    if not cond:
        fail(msg)
    print("ok:", msg)


def start_link_test(extra):
    """Starts `tdh-vision link-test --freeze --print-snapshot` and returns
    (process, snapshot JSON) once it serves."""
    cmd = [TDH_VISION, "link-test", "--config", CONFIG, "--freeze", "--print-snapshot", "--duration", "50"] + extra
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    deadline = time.time() + 20
    while time.time() < deadline:
        line = proc.stdout.readline()
        if not line:
            break
        if line.startswith("{"):
            return proc, json.loads(line)
    proc.kill()
    fail("link-test did not print its snapshot: " + " ".join(cmd))


def stop(proc):
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()


def wait_port(port, timeout=10.0):
    deadline = time.time() + timeout
    while time.time() < deadline:
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=0.5):
                return
        except OSError:
            time.sleep(0.05)
    fail("nothing listens on 127.0.0.1:%d" % port)


def map_entries():
    out = subprocess.run([TDH_REGS, "list", "--json", "--map", MAP], capture_output=True, text=True, check=True)
    return {e["name"]: e for e in json.loads(out.stdout)}


def decode(entry, words):
    """Independent decoder: high word first, two's complement, code * scale."""
    a = entry["address"]
    t = entry["type"]
    if entry["registers"] == 2:
        code = (words[a] << 16) | words[a + 1]
    else:
        code = words[a]
    if t == "i16" and code >= 0x8000:
        code -= 0x10000
    if t == "i32" and code >= 0x80000000:
        code -= 0x100000000
    if t == "f32":
        import struct
        return struct.unpack(">f", struct.pack(">I", code))[0] * entry["scale"]
    return code * entry["scale"]


def mbpoll_words(args, count):
    """Reads `count` input registers from 0 with mbpoll (hex) and returns them."""
    cmd = ["mbpoll", "-1", "-0", "-t", "3:hex", "-r", "0", "-c", str(count)] + args
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=20)
    words = {}
    for line in out.stdout.splitlines():
        line = line.strip()
        if line.startswith("[") and "]:" in line:
            idx, val = line[1:].split("]:", 1)
            words[int(idx)] = int(val.strip(), 16)
    if len(words) != count:
        fail("mbpoll returned %d of %d registers: %s %s" % (len(words), count, out.stdout, out.stderr))
    return [words[i] for i in range(count)]
