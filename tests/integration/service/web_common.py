"""The running loop the web tests look at: `tdh-vision run` with the default
world's true model and its web page on 127.0.0.1, and `tdh-simplc
--program tripout` feeding it camera frames and encoders, all real
processes. A small HTTP client that says what it got."""
import http.client
import json
import os
import subprocess
import tempfile
import time

from service_common import ROOT, TDH_REGS, fail, start_service, stop, wait_port, write_config

TDH_CALIB = os.environ.get("TDH_CALIB", "")
TDH_SIMPLC = os.environ.get("TDH_SIMPLC", "")
MAP = os.path.join(ROOT, "config", "register_map.yaml")


class Loop:
    def __init__(self, port, web_port, token="", pipes=40, web=None, program="tripout", plc_args=(), detect=None):
        self.port, self.web_port = port, web_port
        self.work = tempfile.mkdtemp(prefix=f"tdh-web-{port}-")
        r = subprocess.run([TDH_CALIB, "synth", "--scenario", os.path.join(ROOT, "config", "scenarios", "default.yaml"),
                            "--out", os.path.join(self.work, "synth")], capture_output=True, text=True, timeout=60)
        if r.returncode != 0:
            fail(f"tdh-calib synth: exit {r.returncode}: {r.stderr}")
        with open(os.path.join(self.work, "synth", "truth.yaml")) as src, \
                open(os.path.join(self.work, "model.yaml"), "w") as dst:
            dst.write(src.read())
        shm = f"/tdh_web_{port}_{os.getpid()}"
        web_cfg = {"bind": "127.0.0.1", "port": web_port}
        if token:
            web_cfg["token"] = token
        web_cfg.update(web or {})
        if "image_log" in web_cfg:
            web_cfg["image_log"].setdefault("dir", os.path.join(self.work, "images"))
        self.config = write_config(self.work, port, camera={"source": "shm", "shm": {"name": shm, "lost_after_s": 1.0}},
                                   web=web_cfg, **({"detect": detect} if detect else {}))
        self.service_log = os.path.join(self.work, "vision.log")
        self.service = start_service(self.config, self.service_log)
        self.plc = None
        if not wait_port(port) or not wait_port(web_port):
            self.close()
            fail(f"tdh-vision run does not serve Modbus on {port} and the web page on {web_port}")
        self.plc_log = open(os.path.join(self.work, "simplc.log"), "w")
        self.plc = subprocess.Popen([TDH_SIMPLC, "--vision", f"tcp://127.0.0.1:{port}", "--camera-shm", shm,
                                     "--register-map", MAP, "--scenario",
                                     os.path.join(ROOT, "config", "scenarios", "default.yaml"),
                                     "--program", program, *(["--pipes", str(pipes)] if program == "tripout" else []),
                                     *plc_args],
                                    stdout=self.plc_log, stderr=subprocess.STDOUT)

    def close(self):
        if self.plc:
            stop(self.plc)
            self.plc_log.close()
        stop(self.service)

    def regs(self, *names):
        out = subprocess.run([TDH_REGS, "read", *names, "--map", MAP, "--tcp", f"127.0.0.1:{self.port}", "--json"],
                             capture_output=True, text=True, timeout=10)
        if out.returncode != 0:
            fail(f"tdh-regs read: exit {out.returncode}: {out.stderr}")
        return {e["name"]: e for e in json.loads(out.stdout)}


def get(port, path, method="GET", headers=None, body=None, timeout=10):
    """(status, headers dict with lower-case names, body bytes)."""
    c = http.client.HTTPConnection("127.0.0.1", port, timeout=timeout)
    try:
        c.request(method, path, body=body, headers=headers or {})
        r = c.getresponse()
        return r.status, {k.lower(): v for k, v in r.getheaders()}, r.read()
    finally:
        c.close()


def get_json(port, path):
    status, _, body = get(port, path)
    if status != 200:
        fail(f"GET {path}: {status} {body[:200]!r}")
    return json.loads(body)


def wait_until(fn, timeout, period=0.2):
    deadline = time.time() + timeout
    while time.time() < deadline:
        v = fn()
        if v:
            return v
        time.sleep(period)
    return None
