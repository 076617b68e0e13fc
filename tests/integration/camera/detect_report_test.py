#!/usr/bin/env python3
"""Runs the real `tdh-vision detect-report` on three field scenarios, a few
pairs each, as a user regenerating docs/detection would: the Markdown table
has a row per condition, README.md and the example overlays are written,
the pipe is found on a plain deck, a stand of another size is named with both
diameters and never found, no clutter-only frame gives a pipe, --config
judges the box's own detect.pipe settings, and a bad scenario or config file
is refused naming it.

usage: detect_report_test.py TDH_VISION SOURCE_DIR
"""
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile

VISION, SRC = sys.argv[1], sys.argv[2]
failures = []


def check(ok, what):
    print("%s: %s" % ("ok" if ok else "FAIL", what))
    if not ok:
        failures.append(what)


def field(name):
    return os.path.join(SRC, "config", "scenarios", "field", name + ".yaml")


def main():
    d = tempfile.mkdtemp(prefix="tdh_detect_report_")
    try:
        scen = [field("plain_deck"), field("level_15"), field("wrong_size")]
        p = subprocess.run([VISION, "detect-report", "--pairs", "8", "--clutter", "4", "--examples", "2", "--out", d,
                            "--json", "--scenario"] + scen, capture_output=True, text=True, timeout=300)
        check(p.returncode == 0, "detect-report exits 0 (%d, %s)" % (p.returncode, p.stderr.strip()[-300:]))
        rows = {r["name"]: r for r in json.loads(p.stdout)}
        check(set(rows) == {"field/plain_deck", "field/level_15", "field/wrong_size"}, "one row per condition")
        plain = rows.get("field/plain_deck", {})
        check(plain.get("pairs") == 8, "8 pairs rendered for plain_deck")
        check(plain.get("found_eligible", 0) >= plain.get("eligible", 99) - 1 and plain.get("eligible", 0) >= 6,
              "plain deck: the pipe found in all eligible pairs but one at most (%r)" % plain)
        check(plain.get("max_error_m", 1.0) < 0.015, "plain deck: grab points within 15 mm (%r)" % plain.get("max_error_m"))
        wrong = rows.get("field/wrong_size", {})
        check(wrong.get("found", 1) == 0, "an 88.9 mm stand with the job at 73.0 mm is never found (%r)" % wrong.get("found"))
        check(wrong.get("other_size", 0) >= 4, "...and is named as another size in most pairs (%r of 8)"
              % wrong.get("other_size"))
        check(sum(r["false_pipes"] for r in rows.values()) == 0, "no pipe on the clutter-only frames")
        readme = os.path.join(d, "README.md")
        check(os.path.exists(readme), "README.md written")
        text = open(readme).read() if os.path.exists(readme) else ""
        check("| condition |" in text and "field/level_15" in text, "README.md has the table with every condition")
        pics = [f for f in os.listdir(d) if f.endswith(".jpg")]
        check(len(pics) >= 3 and all(p in text for p in pics), "example overlays written and linked (%d)" % len(pics))
        # The table itself, without --json.
        p = subprocess.run([VISION, "detect-report", "--pairs", "2", "--clutter", "0", "--each", "--scenario",
                            field("plain_deck")], capture_output=True, text=True, timeout=120)
        check(p.returncode == 0 and "| field/plain_deck | 2 |" in p.stdout, "the Markdown table on stdout")
        # --each: a line per pose on stderr, what a technician needs to find a
        # miss or a wrong result in a --dump'ed pair.
        each = [l for l in p.stderr.splitlines() if l.startswith("field/plain_deck pose ")]
        check(len(each) == 2 and all(re.search(r"pose \d+: found, contrast -?\d+ DN, error [0-9.]+ mm, diameter "
                                               r"[0-9.]+ mm, confidence 0\.\d{3}, grab point at \(\d+, \d+\) left, "
                                               r"\(\d+, \d+\) right", l) for l in each),
              "--each: one line per pose with outcome, contrast, error, diameter, confidence and where the pipe is "
              "(%r)" % each)
        # A band's end beyond which its centre stays dark (it runs into a
        # stand or a shadow) is not taken for the pipe's end: with that rule
        # the storm's found share rose from 64.7 % to 72.5 % (100 pairs). Its
        # guards: a pipe of another size read in parts is one object (two
        # 88.9 mm pipes became 73 mm ones without it), and two such ends
        # must still agree (one sunny-afternoon pair was 18 mm off without).
        # A run widened twice over its own threshold, across a specular
        # stripe (the band's lit side is not cut off), took the storm from
        # 37 to 49 of 51; the light pass after a pipe of another size (a light
        # pipe's band split at its shading reads some 84 % of the job's
        # diameter) took level_70 from 76 to 79 of 82. The bounds are
        # regression gates: 46 of 51 and 78 of 82 are the least that pass.
        # A worn pipe's patches read apart made a line 19 mm off (pose 19)
        # until the band's width had to be steady along the axis.
        p = subprocess.run([VISION, "detect-report", "--pairs", "100", "--clutter", "0", "--json", "--scenario",
                            field("storm"), field("wrong_size"), field("sunny_afternoon"), field("level_70"),
                            field("worn_pipe")],
                           capture_output=True, text=True, timeout=600)
        check(p.returncode == 0, "detect-report on storm, wrong_size, sunny_afternoon, level_70, worn_pipe exits 0")
        rows = {r["name"]: r for r in json.loads(p.stdout)} if p.returncode == 0 else {}
        storm = rows.get("field/storm", {})
        check(storm.get("found_eligible", 0) >= 0.90 * storm.get("eligible", 1e9),
              "storm: at least 90 %% of the eligible pipes found (%r of %r)"
              % (storm.get("found_eligible"), storm.get("eligible")))
        light = rows.get("field/level_70", {})
        check(light.get("found_eligible", 0) >= 0.95 * light.get("eligible", 1e9),
              "level_70: at least 95 %% of the eligible pipes found (%r of %r)"
              % (light.get("found_eligible"), light.get("eligible")))
        check(all(rows.get("field/" + n, {}).get("wrong", 1) == 0
                  for n in ("storm", "sunny_afternoon", "level_70", "worn_pipe")),
              "storm, sunny afternoon, level_70 and worn_pipe: no result more than 15 mm off (%r)"
              % {n: rows.get("field/" + n, {}).get("wrong") for n in ("storm", "sunny_afternoon", "level_70", "worn_pipe")})
        check(rows.get("field/wrong_size", {}).get("found", 1) == 0,
              "100 poses of an 88.9 mm pipe with the job at 73 mm: never found (%r)"
              % rows.get("field/wrong_size", {}).get("found"))
        # --config: the box's own detect.pipe settings. A workspace that the
        # poses never present to (y0 beyond 3 m) finds nothing; the shipped
        # file finds as the defaults do; a bad key is refused naming it.
        shipped = os.path.join(SRC, "config", "vision.yaml")
        far = os.path.join(d, "far.yaml")
        with open(shipped) as f:
            text_cfg = f.read()
        with open(far, "w") as f:
            f.write(text_cfg.replace("workspace_y0_m: [1.4, 2.1]", "workspace_y0_m: [3.0, 3.5]"))
        runs = {}
        for name, cfg in (("shipped", shipped), ("far", far)):
            p = subprocess.run([VISION, "detect-report", "--pairs", "8", "--clutter", "0", "--json", "--config", cfg,
                                "--scenario", field("plain_deck")], capture_output=True, text=True, timeout=300)
            check(p.returncode == 0, "detect-report --config %s exits 0 (%s)" % (name, p.stderr.strip()[-200:]))
            runs[name] = json.loads(p.stdout)[0] if p.returncode == 0 else {}
        check(runs["shipped"].get("found") == plain.get("found"),
              "--config with the shipped vision.yaml finds what the defaults find (%r, %r)"
              % (runs["shipped"].get("found"), plain.get("found")))
        check(runs["far"].get("found", 1) == 0 and plain.get("found", 0) > 0,
              "--config with a workspace beyond 3 m finds no pipe (%r)" % runs["far"].get("found"))
        badcfg = os.path.join(d, "badcfg.yaml")
        with open(badcfg, "w") as f:
            f.write(text_cfg.replace("row_step: 2 ", "row_stepp: 2 "))
        p = subprocess.run([VISION, "detect-report", "--pairs", "1", "--config", badcfg, "--scenario",
                            field("plain_deck")], capture_output=True, text=True, timeout=60)
        check(p.returncode == 2 and badcfg in p.stderr and "row_stepp" in p.stderr,
              "a bad --config exits 2 naming the file and the key (%s)" % p.stderr.strip()[-200:])
        bad = os.path.join(d, "bad.yaml")
        with open(bad, "w") as f:
            f.write("render:\n  deck: {texture: marble}\n")
        p = subprocess.run([VISION, "detect-report", "--pairs", "1", "--scenario", bad], capture_output=True, text=True,
                           timeout=60)
        check(p.returncode == 2 and bad in p.stderr and "texture" in p.stderr,
              "a bad scenario exits 2 naming the file and the key (%s)" % p.stderr.strip())
    finally:
        shutil.rmtree(d, ignore_errors=True)


main()
if failures:
    print("%d check(s) failed" % len(failures))
    sys.exit(1)
print("all checks passed")
