#!/usr/bin/env python3
"""Fault-storm soak of the closed loop (run by bench/service/storm.sh; see
bench/service/README.md). A benchmark: it prints figures and a verdict per
target, and its exit status says whether the targets held.

Real processes on loopback: `tdh-vision run` (true model, shared-memory
camera, Modbus TCP on 127.0.0.1 with write_clients [127.0.0.1]) and
`tdh-simplc --program tripout` from 127.0.0.1, restarted whenever it ends.
A monitor reads the registers every 20 ms from 127.0.0.3 (a reader, not a
writer). While they run, one fault at a time at random (a quiet gap of
--gap seconds between them, so the robot resumes and racks pipes):

  garbage        clients from 127.0.0.10-13: random bytes, random PDUs in
                 valid MBAP headers, half headers that never finish
  reconnect      127.0.0.20-21 connect and close as fast as they can, and
                 127.0.0.22 holds more connections than one address may
  unlisted       FC06 / FC16 from 127.0.0.2 and 127.0.0.5 to the heartbeat,
                 command (CALIB_START), gripper_height and the encoders
  jitter         the PLC heartbeat holds still for random spans < its timeout
  pause          the PLC heartbeat stops for longer than its timeout
  camera         the camera feed stops for 1-4 s
  kill           kill -9 of the soft PLC, restarted 1-3 s later

Figures: pipes racked, stops per fault and how fast (at the soft PLC: its
truth log's safety_stop after the fault; at the box: results_valid cleared
in the registers), refused writes (exception 01 replies and the box's
modbus_writes_refused), RSS growth and CPU of tdh-vision."""
import argparse
import csv
import glob
import json
import os
import random
import re
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import threading
import time

import yaml

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
MAP_FILE = os.path.join(ROOT, "config", "register_map.yaml")
SCENARIO = os.path.join(ROOT, "config", "scenarios", "default.yaml")
PLC_ADDRESS = "127.0.0.1"
MONITOR_ADDRESS = "127.0.0.3"


def now():
    return time.monotonic()  # CLOCK_MONOTONIC, the clock of the truth log


def log(msg):
    print(f"[{time.strftime('%H:%M:%S')}] {msg}", flush=True)


class Map:
    def __init__(self):
        doc = yaml.safe_load(open(MAP_FILE))["register_map"]
        self.input = {e["name"]: e for e in doc["input"]}
        self.holding = {e["name"]: e for e in doc["holding"]}
        self.status_bits = {b["name"]: b["bit"] for b in self.input["status"]["bits"]}
        self.enums = {v["name"]: v["value"] for v in self.holding["command"].get("enum", [])}

    def regs(self, entry):
        return 2 if entry["type"] in ("u32", "i32", "f32") else 1


class ModbusConn:
    """A tiny Modbus TCP client from a chosen source address."""

    def __init__(self, source, port, timeout=1.0):
        self.s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.s.settimeout(timeout)
        self.s.bind((source, 0))
        self.s.connect(("127.0.0.1", port))
        self.tid = 0

    def close(self):
        self.s.close()

    def request(self, pdu):
        self.tid = (self.tid + 1) & 0xFFFF
        self.s.sendall(struct.pack(">HHHB", self.tid, 0, len(pdu) + 1, 1) + pdu)
        head = self._recv(7)
        length = struct.unpack(">H", head[4:6])[0]
        return self._recv(length - 1)

    def _recv(self, n):
        b = b""
        while len(b) < n:
            chunk = self.s.recv(n - len(b))
            if not chunk:
                raise ConnectionError("closed by the server")
            b += chunk
        return b

    def read_input(self, address, count):
        r = self.request(struct.pack(">BHH", 4, address, count))
        if r[0] != 4:
            raise ConnectionError(f"exception {r[1] if len(r) > 1 else '?'}")
        return struct.unpack(f">{count}H", r[2:2 + 2 * count])

    def read_holding(self, address, count):
        r = self.request(struct.pack(">BHH", 3, address, count))
        if r[0] != 3:
            raise ConnectionError(f"exception {r[1] if len(r) > 1 else '?'}")
        return struct.unpack(f">{count}H", r[2:2 + 2 * count])


class Monitor(threading.Thread):
    """Reads status and the refusal counters every 20 ms from 127.0.0.3 and
    keeps the times at which results_valid and plc_link_ok changed."""

    def __init__(self, port, m):
        super().__init__(daemon=True)
        self.port, self.m = port, m
        self.stop = threading.Event()
        self.valid_changes = []   # (t, results_valid)
        self.link_changes = []    # (t, plc_link_ok)
        self.camera_changes = []  # (t, camera_left_ok)
        self.writes_refused = None
        self.connections_refused = None
        self.polls = 0
        self.poll_failures = 0
        self.last_status = None
        self.lock = threading.Lock()

    def run(self):
        conn = None
        bv = 1 << self.m.status_bits["results_valid"]
        bl = 1 << self.m.status_bits["plc_link_ok"]
        bc = 1 << self.m.status_bits["camera_left_ok"]
        wr = self.m.input.get("modbus_writes_refused")
        while not self.stop.is_set():
            t = now()
            try:
                if conn is None:
                    conn = ModbusConn(MONITOR_ADDRESS, self.port, timeout=0.5)
                st = conn.read_input(0, 1)[0]
                diag = conn.read_input(wr["address"], 2) if wr else (None, None)
                with self.lock:
                    self.polls += 1
                    self.last_status = st
                    for changes, bit in ((self.valid_changes, bv), (self.link_changes, bl), (self.camera_changes, bc)):
                        v = 1 if st & bit else 0
                        if not changes or changes[-1][1] != v:
                            changes.append((t, v))
                    self.writes_refused, self.connections_refused = diag
            except (OSError, ConnectionError):
                with self.lock:
                    self.poll_failures += 1
                if conn:
                    conn.close()
                conn = None
            time.sleep(max(0.0, 0.02 - (now() - t)))

    def first_change(self, changes, value, after, before):
        with self.lock:
            for t, v in changes:
                if after <= t <= before and v == value:
                    return t
        return None

    def value_at(self, changes, t):
        with self.lock:
            v = None
            for tc, vc in changes:
                if tc > t:
                    break
                v = vc
        return v


class SoftPlc(threading.Thread):
    """Runs tdh-simplc again whenever it ends (killed by the storm, or given up)."""

    def __init__(self, exe, port, shm, work, faults_file, fps):
        super().__init__(daemon=True)
        self.exe, self.port, self.shm, self.work, self.faults_file, self.fps = exe, port, shm, work, faults_file, fps
        self.stop = threading.Event()
        self.proc = None
        self.runs = []  # (start_t, end_t, exit code, truth log, log)
        self.restart_delay_s = 0.0
        self.lock = threading.Lock()
        self.started = threading.Event()

    def run(self):
        n = 0
        while not self.stop.is_set():
            n += 1
            truth = os.path.join(self.work, f"truth-{n:03d}.csv")
            logf = os.path.join(self.work, f"simplc-{n:03d}.log")
            cmd = [self.exe, "--scenario", SCENARIO, "--vision", f"tcp://127.0.0.1:{self.port}",
                   "--register-map", MAP_FILE, "--program", "tripout", "--pipes", "0", "--camera-shm", self.shm,
                   "--fps", str(self.fps), "--truth-log", truth, "--faults", self.faults_file,
                   "--status-period", "10", "--seed", str(1000 + n)]
            t0 = now()
            with open(logf, "w") as out:
                with self.lock:
                    self.proc = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT)
                self.started.set()
                rc = self.proc.wait()
            self.runs.append((t0, now(), rc, truth, logf))
            with self.lock:
                self.proc = None
                delay, self.restart_delay_s = self.restart_delay_s, 1.0
            self.stop.wait(delay)

    def kill9(self, restart_after_s):
        with self.lock:
            if self.proc is None:
                return None
            self.restart_delay_s = restart_after_s
            t = now()
            self.proc.send_signal(signal.SIGKILL)
            return t

    def terminate(self):
        self.stop.set()
        with self.lock:
            if self.proc is not None:
                self.proc.terminate()


# ---- the hostile clients ----

def garbage(port, duration_s, rng, stats):
    def worker(source, seed):
        r = random.Random(seed)
        end = now() + duration_s
        while now() < end:
            try:
                c = ModbusConn(source, port, timeout=0.3)
                kind = r.randrange(3)
                if kind == 0:  # random bytes
                    c.s.sendall(bytes(r.randrange(256) for _ in range(r.randrange(1, 300))))
                elif kind == 1:  # a random PDU in a valid MBAP header
                    pdu = bytes(r.randrange(256) for _ in range(r.randrange(1, 250)))
                    if pdu[0] in (6, 16):  # the box refuses it (not in write_clients) and counts it
                        stats["garbage_writes"] = stats.get("garbage_writes", 0) + 1
                    c.s.sendall(struct.pack(">HHHB", r.randrange(65536), 0, len(pdu) + 1, r.randrange(256)) + pdu)
                else:  # half a header, then silence
                    c.s.sendall(b"\x00\x01\x00")
                    time.sleep(0.2)
                try:
                    c.s.recv(512)
                except OSError:
                    pass
                c.close()
                stats["garbage_connections"] = stats.get("garbage_connections", 0) + 1
            except OSError:
                stats["garbage_refused"] = stats.get("garbage_refused", 0) + 1
                time.sleep(0.05)
    threads = [threading.Thread(target=worker, args=(f"127.0.0.{10 + k}", rng.randrange(1 << 30))) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()


def reconnect_storm(port, duration_s, stats):
    def churn(source):
        end = now() + duration_s
        while now() < end:
            try:
                s = socket.socket()
                s.bind((source, 0))
                s.connect(("127.0.0.1", port))
                s.close()
                stats["reconnects"] = stats.get("reconnects", 0) + 1
            except OSError:
                time.sleep(0.01)

    def hog():
        held = []
        for _ in range(8):  # more than max_clients_per_address
            try:
                held.append(ModbusConn("127.0.0.22", port, timeout=0.5))
            except OSError:
                pass
        time.sleep(duration_s)
        for c in held:
            c.close()
    threads = [threading.Thread(target=churn, args=(a,)) for a in ("127.0.0.20", "127.0.0.21")]
    threads.append(threading.Thread(target=hog))
    for t in threads:
        t.start()
    for t in threads:
        t.join()


def unlisted_writes(port, m, count, rng, stats):
    """Writes from addresses not in write_clients; every reply must be exception 01."""
    h = m.holding
    attacker_height = 0.777  # m: not the scenario's gripper plane
    hcode = int(round(attacker_height / h["gripper_height"].get("scale", 1)))
    writes = [
        struct.pack(">BHH", 6, h["plc_heartbeat"]["address"], 0xBEEF),
        struct.pack(">BHHB", 16, h["command"]["address"], 3, 6) +
        struct.pack(">HHH", m.enums.get("CALIB_START", 1), 0xA5A5, 0),
        struct.pack(">BHHB", 16, h["gripper_height"]["address"], 2, 4) + struct.pack(">I", hcode & 0xFFFFFFFF),
        struct.pack(">BHHB", 16, h["encoder_theta1"]["address"], 2, 4) + struct.pack(">I", 123456),
    ]
    for source in ("127.0.0.2", "127.0.0.5"):
        try:
            c = ModbusConn(source, port)
        except OSError:
            stats["unlisted_connect_failed"] = stats.get("unlisted_connect_failed", 0) + 1
            continue
        for _ in range(count // 2):
            pdu = rng.choice(writes)
            try:
                r = c.request(pdu)
            except (OSError, ConnectionError):
                stats["unlisted_no_reply"] = stats.get("unlisted_no_reply", 0) + 1
                break
            stats["unlisted_sent"] = stats.get("unlisted_sent", 0) + 1
            if r == bytes([pdu[0] | 0x80, 1]):
                stats["unlisted_exception_01"] = stats.get("unlisted_exception_01", 0) + 1
            else:
                stats["unlisted_other_reply"] = stats.get("unlisted_other_reply", 0) + 1
        c.close()
    try:
        mon = ModbusConn(MONITOR_ADDRESS, port)
        hw = mon.read_holding(h["gripper_height"]["address"], 2)
        mon.close()
        if ((hw[0] << 16) | hw[1]) == (hcode & 0xFFFFFFFF):
            stats["attacker_value_stood"] = stats.get("attacker_value_stood", 0) + 1
    except (OSError, ConnectionError):
        pass
    return hcode


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--build", default=os.path.join(ROOT, "build", "release"))
    ap.add_argument("--duration", type=float, default=1800.0)
    ap.add_argument("--warmup", type=float, default=30.0)
    ap.add_argument("--gap", type=float, nargs=2, default=[12.0, 30.0])
    ap.add_argument("--port", type=int, default=15700)
    ap.add_argument("--fps", type=float, default=30.0)
    ap.add_argument("--seed", type=int, default=18)
    ap.add_argument("--keep", action="store_true")
    ap.add_argument("--work", default="")
    a = ap.parse_args()
    rng = random.Random(a.seed)
    vision = os.path.join(a.build, "app", "tdh-vision", "tdh-vision")
    simplc = os.path.join(a.build, "sim_plc", "plc", "tdh-simplc")
    calib = os.path.join(a.build, "app", "tdh-calib", "tdh-calib")
    for exe in (vision, simplc, calib):
        if not os.access(exe, os.X_OK):
            print(f"storm: {exe} not built (ninja -C {a.build} tdh-vision tdh-simplc tdh-calib)", file=sys.stderr)
            return 2
    work = a.work or tempfile.mkdtemp(prefix="tdh-storm-")
    os.makedirs(work, exist_ok=True)
    m = Map()

    subprocess.run([calib, "synth", "--scenario", SCENARIO, "--out", os.path.join(work, "synth")],
                   check=True, capture_output=True)
    os.replace(os.path.join(work, "synth", "truth.yaml"), os.path.join(work, "model.yaml"))
    shm = f"/tdh_storm_{a.port}_{os.getpid()}"
    cfg = yaml.safe_load(open(os.path.join(ROOT, "config", "vision.yaml")))
    cfg["plc_contract"]["register_map"] = MAP_FILE
    cfg["modbus_tcp"].update({"bind": "127.0.0.1", "port": a.port, "write_clients": [PLC_ADDRESS],
                              "max_clients": 8, "max_clients_per_address": 4})
    cfg["modbus_rtu"]["enabled"] = False
    cfg["model"] = {"path": os.path.join(work, "model.yaml")}
    cfg["calibration"]["samples_dir"] = os.path.join(work, "calibration")
    cfg["camera"] = {"source": "shm", "shm": {"name": shm, "lost_after_s": 1.0}}
    cfg.setdefault("logging", {}).update({"level": "info", "repeat_interval_s": 10.0})
    cfg_path = os.path.join(work, "vision.yaml")
    yaml.safe_dump(cfg, open(cfg_path, "w"))
    hb_timeout = float(cfg["plc_contract"]["handshake"]["plc_heartbeat_timeout_s"])
    cam_timeout = float(cfg["health"]["camera_timeout_s"])
    margin = 0.15  # a few PLC scans and one monitor poll, as in the fault-stop test
    limits = {"pause": hb_timeout + margin, "kill": hb_timeout + margin, "camera": cam_timeout + margin}

    env = dict(os.environ)
    env.pop("NOTIFY_SOCKET", None)
    vlog = open(os.path.join(work, "vision.log"), "w")
    vproc = subprocess.Popen([vision, "run", "--config", cfg_path], stdout=vlog, stderr=subprocess.STDOUT, env=env)
    deadline = now() + 20
    while now() < deadline:
        try:
            socket.create_connection(("127.0.0.1", a.port), timeout=0.5).close()
            break
        except OSError:
            time.sleep(0.1)
    faults_file = os.path.join(work, "faults.txt")
    open(faults_file, "w").close()
    plc = SoftPlc(simplc, a.port, shm, work, faults_file, a.fps)
    plc.start()
    plc.started.wait(10)
    mon = Monitor(a.port, m)
    mon.start()
    hz = os.sysconf("SC_CLK_TCK")

    def ticks():
        f = open(f"/proc/{vproc.pid}/stat").read().rsplit(")", 1)[1].split()
        return int(f[11]) + int(f[12])

    def rss_kb():
        for line in open(f"/proc/{vproc.pid}/status"):
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
        return 0

    log(f"storm: work {work}; tdh-vision pid {vproc.pid} on 127.0.0.1:{a.port}, write_clients [{PLC_ADDRESS}]; "
        f"warm-up {a.warmup:.0f} s, then {a.duration:.0f} s of faults")
    time.sleep(a.warmup)
    t_start = now()
    tick0, rss0 = ticks(), rss_kb()
    rss_peak = rss0
    faults = []  # dicts: kind, t, end, params
    stats = {}
    attacker_codes = set()
    kinds = ["garbage", "reconnect", "unlisted", "jitter", "pause", "camera", "kill"]
    next_sample = now() + 5
    rss_samples = []
    while now() - t_start < a.duration and vproc.poll() is None:
        gap = rng.uniform(*a.gap)
        end_gap = now() + gap
        while now() < end_gap:
            time.sleep(0.5)
            if now() >= next_sample:
                r = rss_kb()
                rss_peak = max(rss_peak, r)
                rss_samples.append((now() - t_start, r))
                next_sample += 5
        if now() - t_start >= a.duration or vproc.poll() is not None:
            break
        kind = rng.choice(kinds)
        f = {"kind": kind, "t": now()}
        if kind == "garbage":
            d = rng.uniform(3, 8)
            garbage(a.port, d, rng, stats)
        elif kind == "reconnect":
            d = rng.uniform(3, 8)
            reconnect_storm(a.port, d, stats)
        elif kind == "unlisted":
            attacker_codes.add(unlisted_writes(a.port, m, rng.randrange(20, 100), rng, stats))
        elif kind == "jitter":
            d = rng.uniform(8, 20)
            hold = round(0.5 * hb_timeout, 2)
            f["params"] = f"{d:.1f} s, holds up to {hold} s"
            with open(faults_file, "a") as ff:
                ff.write(f"heartbeat_jitter {d:.2f} {hold}\n")
            time.sleep(d)
        elif kind == "pause":
            d = rng.uniform(1.5 * hb_timeout, 3.0 * hb_timeout)
            f["params"] = f"{d:.1f} s"
            with open(faults_file, "a") as ff:
                ff.write(f"heartbeat_pause {d:.2f}\n")
            time.sleep(d)
        elif kind == "camera":
            d = rng.uniform(1.0, 4.0)
            f["params"] = f"{d:.1f} s"
            with open(faults_file, "a") as ff:
                ff.write(f"camera_drop {d:.2f}\n")
            time.sleep(d)
        elif kind == "kill":
            d = rng.uniform(1.0, 3.0)
            f["params"] = f"restart after {d:.1f} s"
            t_kill = plc.kill9(d)
            if t_kill is None:
                continue
            f["t"] = t_kill
            time.sleep(d)
        f["end"] = now()
        faults.append(f)
        log(f"fault {len(faults)}: {kind} {f.get('params', '')} ({f['end'] - f['t']:.1f} s)")
    t_end = now()
    tick1, rss1 = ticks(), rss_kb()
    vision_alive = vproc.poll() is None
    # A last check of the holding block: none of the attackers' values stands.
    try:
        c = ModbusConn(MONITOR_ADDRESS, a.port)
        gh = m.holding["gripper_height"]
        hw = c.read_holding(gh["address"], 2)
        final_height_code = (hw[0] << 16) | hw[1]
        c.close()
    except (OSError, ConnectionError):
        final_height_code = None
    mon.stop.set()
    plc.terminate()
    plc.join(10)
    if vproc.poll() is None:
        vproc.terminate()
        try:
            vproc.wait(10)
        except subprocess.TimeoutExpired:
            vproc.kill()
    mon.join(2)

    # ---- analysis ----
    stops, grabs, racked, resumes = [], [], 0, 0
    followed = []  # (t, followed) changes
    gate_at_grab = []
    for t0, t1, rc, truth, logf in plc.runs:
        if not os.path.exists(truth):
            continue
        with open(truth, newline="") as fh:
            prev_f = None
            for row in csv.DictReader(fh):
                try:
                    t = float(row["t_s"])
                except (TypeError, ValueError):
                    continue  # the last row of a killed run may be cut
                fo = row.get("followed") in ("1", "true")
                if fo != prev_f:
                    followed.append((t, fo))
                    prev_f = fo
                ev = row.get("events") or ""
                if not ev:
                    continue
                for e in ev.split(";"):
                    if e.startswith("safety_stop"):
                        stops.append((t, e.split(":", 1)[-1]))
                    elif e == "grab_attempt":
                        grabs.append(t)
                        gate_at_grab.append(row.get("gate_usable") in ("1", "true"))
                    elif e == "pipe_racked":
                        racked += 1
                    elif e == "resume":
                        resumes += 1
    applied = []  # (t, line) from the soft PLC logs
    for _, _, _, _, logf in plc.runs:
        for line in open(logf, errors="replace"):
            mm = re.search(r"fault injection: (.*) at t=([0-9.]+)", line)
            if mm:
                applied.append((float(mm.group(2)), mm.group(1)))

    def following_at(t):
        v = False
        for tc, fo in followed:
            if tc > t:
                break
            v = fo
        return v

    rows = []
    by_kind = {}
    expect_stop = {"pause", "camera", "kill"}
    fault_windows = []
    for f in faults:
        kind = f["kind"]
        t = f["t"]
        if kind in ("pause", "camera", "jitter"):
            word = {"pause": "heartbeat_pause", "camera": "camera_drop", "jitter": "heartbeat_jitter"}[kind]
            cand = [ta for ta, line in applied if line.startswith(word) and t - 0.5 <= ta <= t + 2.0]
            if cand:
                t = cand[0]
        f["t_applied"] = t
        fault_windows.append((t, f["end"] + 2.0))
        k = by_kind.setdefault(kind, {"n": 0, "stops": 0, "following": 0, "plc_stop_ms": [], "box_ms": [],
                                      "late": 0, "missed": 0, "stops_during": 0})
        k["n"] += 1
        if kind in expect_stop:
            limit = limits[kind]
            # The box's side: the status bit of the fault clears (results_valid
            # with it, by design): camera_left_ok for a camera drop,
            # plc_link_ok for a heartbeat pause or a dead PLC.
            changes = mon.camera_changes if kind == "camera" else mon.link_changes
            box = mon.first_change(changes, 0, t, t + limit + 2.0)
            was_set = mon.value_at(changes, t)
            if was_set == 0:
                box_ms = 0.0  # already clear when the fault came (a fault just before)
            else:
                box_ms = (box - t) * 1e3 if box is not None else None
            inval = mon.first_change(mon.valid_changes, 0, t, t + limit + 2.0)
            if mon.value_at(mon.valid_changes, t) == 1 and inval is not None:
                k.setdefault("valid_cleared_ms", []).append((inval - t) * 1e3)
            if box_ms is not None:
                k["box_ms"].append(box_ms)
            fol = following_at(t) if kind != "kill" else False
            s = [ts for ts, _ in stops if t <= ts <= t + limit + 2.0]
            # A heartbeat pause can only be seen once the heartbeat has been
            # still for its timeout; until then the result stays valid by
            # contract, and a robot that finishes its grab meanwhile (lift,
            # rack: it holds the pipe and follows no result) has nothing to
            # stop. So with no stop in the window, the PLC's stop is expected
            # only when it still followed when the box reacted; otherwise the
            # box's reaction is the judge.
            if fol and not s and box_ms is not None and not following_at(t + box_ms / 1e3):
                fol = False
                k["follow_ended"] = k.get("follow_ended", 0) + 1
            stop_ms = None
            if fol:
                k["following"] += 1
                if s:
                    stop_ms = (s[0] - t) * 1e3
                    k["plc_stop_ms"].append(stop_ms)
                    k["stops"] += 1
            reaction = stop_ms if fol else box_ms
            if reaction is None:
                k["missed"] += 1
            elif reaction > limit * 1e3:
                k["late"] += 1
            rows.append((kind, f.get("params", ""), fol, stop_ms, box_ms, limit * 1e3))
        else:
            k["stops_during"] += sum(1 for ts, _ in stops if t <= ts <= f["end"] + 1.0)
    unexplained = [s for s in stops if not any(a0 <= s[0] <= a1 for a0, a1 in fault_windows)]
    # A grab is on a valid result when the box said results_valid at that time
    # and the soft PLC's gate passed it in that scan.
    # The soft PLC's gate in the scan of the grab is what it acted on: it
    # passes only with results_valid set and a fresh result counter, read
    # in that scan. The 20 ms monitor, on its own connection, may have seen
    # an older state; its disagreements are reported, not judged.
    grabs_invalid = sum(1 for gate in gate_at_grab if not gate)
    grabs_monitor_invalid = sum(1 for t in grabs if mon.value_at(mon.valid_changes, t) == 0)
    cpu = (tick1 - tick0) / hz / (t_end - t_start) * 100.0
    growth = rss1 - rss0

    def pct(v, p):
        if not v:
            return float("nan")
        v = sorted(v)
        return v[min(len(v) - 1, int(p * (len(v) - 1) + 0.5))]

    print()
    print(f"storm: {t_end - t_start:.0f} s of faults ({len(faults)} faults), load average "
          f"{open('/proc/loadavg').read().split()[0:3]} on {os.cpu_count()} cores")
    print(f"pipes racked: {racked}; grab attempts {len(grabs)}, of them on an invalid result (the PLC's gate in "
          f"that scan): {grabs_invalid} (the monitor's last poll before them showed results_valid clear for "
          f"{grabs_monitor_invalid}); soft PLC runs {len(plc.runs)}; resumes after a stop {resumes}")
    print(f"{'fault':<10} {'n':>3} {'moving':>6} {'stops':>5} {'PLC stop ms p50/max':>20} "
          f"{'box bit cleared ms p50/max':>27} {'limit ms':>8} {'late':>4} {'missed':>6} {'stops(no-stop faults)':>21}")
    for kind in kinds:
        k = by_kind.get(kind)
        if not k:
            continue
        lim = f"{limits[kind] * 1e3:.0f}" if kind in limits else "-"
        ps = f"{pct(k['plc_stop_ms'], .5):.0f}/{max(k['plc_stop_ms']):.0f}" if k["plc_stop_ms"] else "-"
        bs = f"{pct(k['box_ms'], .5):.0f}/{max(k['box_ms']):.0f}" if k["box_ms"] else "-"
        nostop = "-" if kind in expect_stop else str(k["stops_during"])
        print(f"{kind:<10} {k['n']:>3} {k['following']:>6} {k['stops']:>5} {ps:>20} {bs:>27} {lim:>8} "
              f"{k['late']:>4} {k['missed']:>6} {nostop:>21}")
    for kind in expect_stop:
        n = by_kind.get(kind, {}).get("follow_ended", 0)
        if n:
            print(f"{kind}: {n} found the robot following but its follow ended (grab done on a result still valid) "
                  f"before the box reacted; judged by the box's reaction")
    for kind in expect_stop:
        v = by_kind.get(kind, {}).get("valid_cleared_ms")
        if v:
            print(f"{kind}: results_valid cleared {pct(v, .5):.0f} ms p50, {max(v):.0f} ms max after the fault "
                  f"({len(v)} faults that found it set)")
    print(f"stops outside any fault window: {len(unexplained)} {unexplained[:5]}")
    sent = stats.get("unlisted_sent", 0)
    e01 = stats.get("unlisted_exception_01", 0)
    print(f"refused writes: {sent} sent from unlisted addresses, {e01} answered with exception 01, "
          f"{stats.get('unlisted_other_reply', 0)} other replies; the box's modbus_writes_refused {mon.writes_refused}, "
          f"modbus_connections_refused {mon.connections_refused}")
    print(f"attackers' gripper_height code {sorted(attacker_codes)} in the holding block at the end: "
          f"{final_height_code in attacker_codes if final_height_code is not None else 'unread'}")
    print(f"hostile clients: {stats.get('garbage_connections', 0)} garbage connections "
          f"({stats.get('garbage_refused', 0)} refused at connect), {stats.get('reconnects', 0)} reconnects")
    print(f"monitor: {mon.polls} polls, {mon.poll_failures} failed")
    print(f"tdh-vision: alive at the end {vision_alive}; CPU {cpu:.1f} % of one core over {t_end - t_start:.0f} s; "
          f"RSS {rss0} kB after warm-up, {rss1} kB at the end, growth {growth} kB, peak {rss_peak} kB")

    verdicts = []

    def verdict(ok, what):
        verdicts.append(ok)
        print(("ok: " if ok else "FAIL: ") + what)
    late = sum(by_kind.get(k, {}).get("late", 0) + by_kind.get(k, {}).get("missed", 0) for k in expect_stop)
    verdict(late == 0, f"every fault gave its stop within the documented time ({late} late or missed)")
    gw = stats.get("garbage_writes", 0)
    verdict(e01 == sent and sent > 0 and stats.get("unlisted_other_reply", 0) == 0 and
            (mon.writes_refused is None or mon.writes_refused == (sent + gw) % 65536),
            f"every write from an unlisted address was refused ({e01} of {sent} with exception 01; the box "
            f"counted {mon.writes_refused} = these + {gw} FC06/FC16 PDUs of the garbage clients)")
    verdict(final_height_code not in attacker_codes and stats.get("attacker_value_stood", 0) == 0,
            f"no attacker's value stood in the holding block (checked after each burst and at the end)")
    verdict(growth < 1024, f"RSS growth under 1 MB ({growth} kB)")
    verdict(grabs_invalid == 0, f"no pipe grabbed on an invalid result ({grabs_invalid})")
    verdict(vision_alive, "tdh-vision ran to the end")
    summary = {"duration_s": t_end - t_start, "faults": len(faults), "racked": racked, "grabs": len(grabs),
               "grabs_invalid": grabs_invalid, "by_kind": by_kind, "unexplained_stops": len(unexplained),
               "refused_sent": sent, "refused_e01": e01, "writes_refused_register": mon.writes_refused,
               "cpu_pct": cpu, "rss0_kb": rss0, "rss1_kb": rss1, "rss_peak_kb": rss_peak, "rss": rss_samples,
               "stats": stats}
    json.dump(summary, open(os.path.join(work, "summary.json"), "w"), indent=1)
    print(f"logs and summary.json in {work}")
    return 0 if all(verdicts) else 1


if __name__ == "__main__":
    sys.exit(main())
