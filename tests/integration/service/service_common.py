"""Helpers of the service's integration tests: a private vision.yaml on a
port of 15400-15499, `tdh-vision run` as a real process, tdh-regs as the
PLC side, everything on 127.0.0.1."""
import json
import os
import subprocess
import sys

import yaml

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from itest_common import check, fail, port_open, stop  # noqa: E402,F401

ROOT = os.environ["TDH_SOURCE_DIR"]
TDH_VISION = os.environ["TDH_VISION"]
TDH_REGS = os.environ["TDH_REGS"]
MAP = os.path.join(ROOT, "config", "register_map.yaml")


def write_config(workdir, port, **overrides):
    """vision.yaml of the repository with this test's port, paths and overrides
    ({"section": {key: value}})."""
    with open(os.path.join(ROOT, "config", "vision.yaml")) as f:
        cfg = yaml.safe_load(f)
    cfg["plc_contract"]["register_map"] = MAP
    cfg["modbus_tcp"].update({"bind": "127.0.0.1", "port": port})
    cfg["modbus_rtu"]["enabled"] = False
    cfg["model"] = {"path": os.path.join(workdir, "model.yaml")}
    cfg["calibration"]["samples_dir"] = os.path.join(workdir, "calibration")
    # The web page on loopback, 1000 above the Modbus port (never the shared 8080).
    cfg.setdefault("web", {}).update({"bind": "127.0.0.1", "port": port + 1000})
    # The image log only where a test asks for it (web.image_log.enabled), in its own directory.
    cfg["web"].setdefault("image_log", {}).update({"enabled": False, "dir": os.path.join(workdir, "images")})
    for section, values in overrides.items():
        cfg.setdefault(section, {}).update(values)
    path = os.path.join(workdir, "vision.yaml")
    with open(path, "w") as f:
        yaml.safe_dump(cfg, f)
    return path


def wait_port(port, timeout=15.0):
    return port_open(port, timeout)


def start_service(config, log_path, extra_env=None):
    env = dict(os.environ)
    env.pop("NOTIFY_SOCKET", None)
    if extra_env:
        env.update(extra_env)
    log = open(log_path, "w")
    return subprocess.Popen([TDH_VISION, "run", "--config", config], stdout=log, stderr=subprocess.STDOUT, env=env)


def regs(port, *args):
    out = subprocess.run([TDH_REGS, *args, "--map", MAP, "--tcp", f"127.0.0.1:{port}", "--json"],
                         capture_output=True, text=True, timeout=10)
    if out.returncode != 0:
        fail(f"tdh-regs {' '.join(args)}: exit {out.returncode}: {out.stderr}")
    return json.loads(out.stdout) if out.stdout.strip() else None


def read(port, *names):
    return {e["name"]: e for e in regs(port, "read", *names)}


def write(port, name, value):
    out = subprocess.run([TDH_REGS, "write", name, str(value), "--map", MAP, "--tcp", f"127.0.0.1:{port}"],
                         capture_output=True, text=True, timeout=10)
    if out.returncode != 0:
        fail(f"tdh-regs write {name} {value}: exit {out.returncode}: {out.stderr}")


def status_bits(port):
    return read(port, "status")["status"]["bits"]
