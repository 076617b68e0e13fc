"""tdh-regs as on an installed box, run from a directory that has nothing to
do with the source tree, against `tdh-vision link-test`:
  - the register map is found without --map, in the order --map,
    $TDH_REGISTER_MAP, ./config/register_map.yaml,
    /etc/tdh-vision/register_map.yaml (the last through a private mount
    namespace that lays a map over /etc for this process only); --verbose
    says which file and why, and with none found the message names every
    path tried;
  - a local map whose version differs from the box's map_version warns in
    words on every command, and writes are refused (exit 2, nothing sent)
    unless --force;
  - read, dump --csv and --json print values at their resolution."""
import csv
import io
import json
import os
import shutil
import subprocess
import sys
import tempfile

import peers_common as pc

PORT = int(sys.argv[1]) if len(sys.argv) > 1 else 15044
BOX = "127.0.0.1:%d" % PORT
SYSTEM_MAP = "/etc/tdh-vision/register_map.yaml"


def regs(args, cwd, env_map=None, wrap=None):
    env = dict(os.environ)
    env.pop("TDH_REGISTER_MAP", None)
    if env_map is not None:
        env["TDH_REGISTER_MAP"] = env_map
    cmd = [pc.TDH_REGS] + args
    if wrap:
        cmd = wrap + cmd
    return subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=20)


def with_map_in_etc(layer):
    """Runs a command in a user + mount namespace where /etc has `layer`
    (a directory holding tdh-vision/register_map.yaml) laid over it, read-only."""
    script = 'mount -t overlay overlay -o lowerdir=%s:/etc /etc && exec "$@"' % layer
    return ["unshare", "-rm", "sh", "-c", script, "sh"]


def versioned_map(path, version):
    """A copy of the product map that says it is `version` (and publishes it)."""
    with open(pc.MAP) as f:
        text = f.read()
    out, block = [], None
    for line in text.splitlines(keepends=True):
        if line.startswith("  version: "):
            line = "  version: %d\n" % version
        if line.strip().startswith("- name: "):
            block = line.split("name:", 1)[1].strip()
        if block in ("map_version", "holding_map_version") and line.strip().startswith("initial:"):
            line = line.split("initial:")[0] + "initial: %d\n" % version
        out.append(line)
    with open(path, "w") as f:
        f.write("".join(out))


def product_map_version():
    """The version the product map declares (and the box publishes)."""
    with open(pc.MAP) as f:
        for line in f:
            if line.startswith("  version: "):
                return int(line.split(":", 1)[1])
    raise SystemExit("%s: no register_map.version" % pc.MAP)


def main():
    entries = pc.map_entries()
    ver = product_map_version()
    other = ver + 1
    work = tempfile.mkdtemp(prefix="tdh-regs-install-")
    elsewhere = os.path.join(work, "somewhere", "else")
    os.makedirs(elsewhere)
    etc_like = os.path.join(work, "etc-layer", "tdh-vision")
    os.makedirs(etc_like)
    etc_map = os.path.join(etc_like, "register_map.yaml")
    shutil.copyfile(pc.MAP, etc_map)
    proc, snap = pc.start_link_test(["--tcp-port", str(PORT), "--bind", "127.0.0.1"])
    try:
        pc.wait_port(PORT)
        # Nothing to find: every place looked at is named, in order.
        if not os.path.exists(SYSTEM_MAP):
            r = regs(["read", "--tcp", BOX, "grab_x"], elsewhere)
            pc.check(r.returncode == 2, "no map anywhere: exit 2 (got %d)" % r.returncode)
            tried = [l.strip() for l in r.stderr.splitlines() if l.startswith("  ")]
            pc.check(len(tried) == 4 and tried[0].startswith("--map") and tried[1].startswith("$TDH_REGISTER_MAP")
                     and tried[2].startswith("./config/register_map.yaml (%s/config/register_map.yaml)" % elsewhere)
                     and tried[3].startswith(SYSTEM_MAP), "the message names the four places tried: %s" % tried)
            pc.check("--map FILE" in r.stderr and "TDH_REGISTER_MAP=FILE" in r.stderr, "... and how to give one")
        else:
            print("note: %s exists on this machine; the none-found case is not checked" % SYSTEM_MAP)

        # $TDH_REGISTER_MAP pointing at an /etc-style copy.
        r = regs(["read", "--tcp", BOX, "--verbose", "grab_x", "setpoint_theta1"], elsewhere, env_map=etc_map)
        pc.check(r.returncode == 0, "from %s with $TDH_REGISTER_MAP: exit 0 (%s)" % (elsewhere, r.stderr.strip()))
        pc.check("register map %s (version %d, from $TDH_REGISTER_MAP)" % (etc_map, ver) in r.stderr,
                 "--verbose names the file and that it came from $TDH_REGISTER_MAP")
        values = {l.split()[2]: l.split()[3] for l in r.stdout.splitlines()[1:]}
        pc.check(values["grab_x"] == pc.text_at_resolution(entries["grab_x"], snap["values"]["grab_x"]),
                 "grab_x read at 0.1 mm: %s (published %r)" % (values["grab_x"], snap["values"]["grab_x"]))
        pc.check(values["setpoint_theta1"] == "%.6f" % snap["values"]["setpoint_theta1"],
                 "setpoint_theta1 read at 1 urad: %s" % values["setpoint_theta1"])

        # ./config/register_map.yaml relative to where the engineer stands.
        here = os.path.join(work, "project")
        os.makedirs(os.path.join(here, "config"))
        shutil.copyfile(pc.MAP, os.path.join(here, "config", "register_map.yaml"))
        r = regs(["list", "--verbose"], here)
        pc.check(r.returncode == 0 and "from ./config/register_map.yaml" in r.stderr,
                 "without the variable, ./config/register_map.yaml is used: " + r.stderr.strip())
        # The order: the variable before ./config, --map before both.
        bad = os.path.join(work, "not-a-map.yaml")
        with open(bad, "w") as f:
            f.write("register_map: {version: 1}\n")
        r = regs(["list", "--verbose"], here, env_map=etc_map)
        pc.check("from $TDH_REGISTER_MAP" in r.stderr, "$TDH_REGISTER_MAP comes before ./config")
        r = regs(["list", "--verbose", "--map", os.path.join(here, "config", "register_map.yaml")], here, env_map=bad)
        pc.check(r.returncode == 0 and "from --map" in r.stderr, "--map comes before $TDH_REGISTER_MAP")
        r = regs(["list", "--map", bad], here, env_map=etc_map)
        pc.check(r.returncode == 2 and bad in r.stderr, "a bad --map is an error naming it, never replaced by another "
                 "file: " + r.stderr.strip().splitlines()[0])
        r = regs(["list", "--verbose"], here, env_map=os.path.join(work, "moved.yaml"))
        pc.check(r.returncode == 0 and "moved.yaml: not found; looking further" in r.stderr
                 and "from ./config/register_map.yaml" in r.stderr,
                 "a stale $TDH_REGISTER_MAP is said, and the search goes on")

        # /etc/tdh-vision/register_map.yaml, where the package installs it.
        probe = subprocess.run(with_map_in_etc(os.path.dirname(etc_like)) + ["test", "-f", SYSTEM_MAP],
                               capture_output=True, text=True)
        if probe.returncode != 0:
            pc.fail("cannot lay a map over /etc in a private mount namespace (unshare -rm, overlayfs): "
                    + probe.stderr.strip())
        r = regs(["read", "--tcp", BOX, "--verbose", "--json", "grab_x"], elsewhere,
                 wrap=with_map_in_etc(os.path.dirname(etc_like)))
        pc.check(r.returncode == 0 and "register map %s (version %d, from the installed package)" % (SYSTEM_MAP, ver) in r.stderr,
                 "with nothing else, %s is used: %s" % (SYSTEM_MAP, r.stderr.strip()))
        pc.check(json.loads(r.stdout)[0]["value"] == pc.at_resolution(entries["grab_x"], snap["values"]["grab_x"]),
                 "... and decodes grab_x")

        # JSON numbers and CSV at the resolution.
        r = regs(["read", "--tcp", BOX, "--json", "grab_x", "setpoint_theta3", "axis_x", "grab_x_f32", "stereo_points"],
                 elsewhere, env_map=etc_map)
        got = {e["name"]: e for e in json.loads(r.stdout)}
        for name in got:
            want = pc.at_resolution(entries[name], snap["values"][name])
            pc.check(got[name]["value"] == want and got[name]["text"] == pc.text_at_resolution(entries[name], snap["values"][name]),
                     "JSON %s: %r (text %s), published %r" % (name, got[name]["value"], got[name]["text"],
                                                               snap["values"][name]))
        pc.check('"value": 128' in r.stdout, "a count is a JSON integer")
        r = regs(["dump", "--csv", "--tcp", BOX], elsewhere, env_map=etc_map)
        rows = list(csv.DictReader(io.StringIO(r.stdout)))
        pc.check(all(len(row) == 8 and None not in row for row in rows), "dump --csv: every row has its 8 columns")
        byname = {row["name"]: row for row in rows}
        pc.check(byname["grab_x"]["value"] == pc.text_at_resolution(entries["grab_x"], snap["values"]["grab_x"]),
                 "dump --csv grab_x at its resolution: " + byname["grab_x"]["value"])
        pc.check(byname["status"]["value"].split("|")[:2] == ["online", "results_valid"],
                 "dump --csv status: the set bits joined by | " + byname["status"]["value"])

        # A local map of another version: warned, writes refused unless --force.
        v3 = os.path.join(work, "register_map_other.yaml")
        versioned_map(v3, other)
        r = regs(["read", "--tcp", BOX, "grab_x"], elsewhere, env_map=v3)
        warning = r.stderr.strip()
        pc.check(r.returncode == 0 and r.stdout.count("grab_x") == 1, "read with another map version still reads")
        pc.check(("serves register map version %d" % ver) in warning and ("is version %d" % other) in warning
                 and "writes are refused" in warning, "... with a warning in words: " + warning)
        r = regs(["watch", "--tcp", BOX, "--count", "1", "grab_x"], elsewhere, env_map=v3)
        pc.check(("is version %d" % other) in r.stderr and ("MAP MISMATCH: box v%d, local v%d" % (ver, other)) in r.stdout,
                 "watch warns too, and says it in its header")
        r = regs(["write", "--tcp", BOX, "gripper_height", "0.25"], elsewhere, env_map=v3)
        pc.check(r.returncode == 2 and "refused" in r.stderr, "write with another map version: refused, exit 2")
        r = regs(["read", "--tcp", BOX, "--json", "gripper_height"], elsewhere, env_map=etc_map)
        pc.check(json.loads(r.stdout)[0]["value"] is None, "... and nothing was written (gripper_height still invalid)")
        r = regs(["write", "--tcp", BOX, "--force", "gripper_height", "0.25"], elsewhere, env_map=v3)
        pc.check(r.returncode == 0, "write --force: exit 0")
        r = regs(["read", "--tcp", BOX, "--json", "gripper_height"], elsewhere, env_map=etc_map)
        pc.check(json.loads(r.stdout)[0]["value"] == 0.25, "... and the box has gripper_height 0.25 m")
        r = regs(["write", "--tcp", BOX, "gripper_height", "0.3"], elsewhere, env_map=etc_map)
        pc.check(r.returncode == 0 and r.stderr == "", "with the matching map: written, no warning")
        r = regs(["check", "--tcp", BOX, "--duration", "0.5"], elsewhere, env_map=v3)
        line = next((l for l in r.stdout.splitlines() if "map version" in l), "")
        pc.check(r.returncode == 1 and line.startswith("fail") and ("box serves version %d" % ver) in line,
                 "check: the map version line fails: " + line)
    finally:
        pc.stop(proc)
    print("1 passed, 0 failed")


if __name__ == "__main__":
    main()
