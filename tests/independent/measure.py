#!/usr/bin/python3
"""Measure the product's pipe detector and calibration solver on the independent test set.

The set (tests/independent/README.md) is generated here, deterministically,
into a temporary directory: stereo pairs of two rigs of our own with their
truth, and LED calibration samples with arm errors of our own shapes. The
product's real tools run on it (`tdh-vision locate` per pair with the true
model; `tdh-calib solve` for every method it offers, with and without its arm
term, and with a surveyed reference when it takes one) and the figures are
printed as Markdown tables.

    measure.py [--build DIR] [--quick] [--keep DIR] [--check]

--check exits 1 unless what must hold on any honest detector and solver
holds: no tool crashes on any input, every pipe result is within 15 mm of the
truth or refused, no pipe is reported on a frame without one nor a grab
point on a frame where the right answer is a refusal (two pipes, a pipe
lighter than the deck: scenes.py's `expect`), and every
solved model triangulates the validation points (no NaN). The stricter
targets (found %, errors against the oracle) are printed, never asserted.
"""

import argparse
import json
import math
import os
import re
import resource
import subprocess
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

import calibset  # noqa: E402
import modelfile  # noqa: E402
import render  # noqa: E402
import rig as rigmod  # noqa: E402
import scenes  # noqa: E402

WRONG_MM = 15.0      # a result further than this from the truth is wrong
CRASH_PREFIXES = ("locate crashed", "locate printed no JSON", "tdh-calib solve crashed")
SAMPLE_COLUMNS = ["x0", "y0", "z0", "theta1", "xl", "yl", "xr", "yr"]


def _child_cpu():
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def run(cmd, timeout=300):
    """Run a tool; returns exit status, stdout, stderr and its CPU time (the machine may be shared)."""
    t = _child_cpu()
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
        return p.returncode, p.stdout, p.stderr, _child_cpu() - t
    except subprocess.TimeoutExpired:
        return "timeout", "", f"timed out after {timeout} s", _child_cpu() - t


def crashed(rc):
    """A crash: killed by a signal, timed out, or an exit status outside the documented 0/1/2."""
    return rc == "timeout" or not isinstance(rc, int) or rc < 0 or rc > 2


# ---------------------------------------------------------------- detection
def _detect_one(args):
    """Render one pair, write it, run locate on it: (result, truth line, render CPU s). Runs in a worker."""
    idx, quick, tools, work, models, commission = args
    p = _pairs(quick)[idx]
    t0 = time.process_time()
    left, right = scenes.render_pair(p)
    t_render = time.process_time() - t0
    lp = os.path.join(work, f"{p.key}_left.png")
    rp = os.path.join(work, f"{p.key}_right.png")
    render.write_png(lp, left)
    render.write_png(rp, right)
    line = json.dumps(dict(key=p.key, condition=p.condition, left=lp, right=rp, **p.truth))
    cmd = [tools["vision"], "locate", "--model", models[p.rig.name], "--left", lp, "--right", rp,
           "--theta1", repr(p.theta1), "--plane-height", repr(p.h0), "--json"]
    if commission:
        # The box commissioned for this rig (COMMISSIONING) and told the job's
        # pipe size, as the PLC writes pipe_diameter when the job changes.
        cmd += ["--config", commission]
        if p.truth.get("pipe"):
            cmd += ["--pipe-diameter", repr(p.truth["diameter_m"])]
    rc, out, err, dt = run(cmd, timeout=60)
    res = dict(key=p.key, condition=p.condition, truth=p.truth, rc=rc, time_s=dt,
               cmd=" ".join(cmd), found=False, err_mm=None, reason=None)
    if crashed(rc):
        res["crash"] = f"exit {rc}: {err.strip()[-300:]}"
    else:
        try:
            js = json.loads(out) if rc == 0 else {}
        except json.JSONDecodeError:
            js = {}
            res["crash"] = f"output is not JSON: {out[:200]!r}"
        res["found"] = bool(js.get("pipe_found"))
        res["reason"] = js.get("reason") or (err.strip() if rc else None)
        res["confidence"] = js.get("confidence")
        res["diameter_mm"] = 1000 * js["diameter_m"] if js.get("diameter_m") else None
        if res["found"]:
            g = np.array(js.get("grab_point_m") or [np.nan] * 3, float)
            if p.truth["pipe"]:
                res["err_mm"] = float(np.linalg.norm(g - np.array(p.truth["grab"])) * 1000)
            res["grab"] = g.tolist()
            if p.truth["pipe"] and p.truth.get("other_grabs"):
                res["err_nearest_mm"] = min(float(np.linalg.norm(g - np.array(q)) * 1000)
                                            for q in [p.truth["grab"]] + p.truth["other_grabs"])
    return res, line, t_render


_PAIRS = {}


def _pairs(quick):
    if quick not in _PAIRS:
        _PAIRS[quick] = scenes.make_pairs(quick=quick)
    return _PAIRS[quick]


# What a commissioning engineer sets for these rigs (`detect.pipe` of the
# box's vision.yaml): where the set presents pipes (scenes._workspace_point:
# x within 0.38 m, y 1.45-2.3 m in front of the torso, turned by theta1
# -0.12..0.08 rad; base-frame bounds with 10 cm of margin, as the shipped
# file has around the default world's), and the stereo region forward to
# 2.3 m plus the pipe's lean and margin. The default world's values in the
# shipped file stop at y0 = 2.1 m.
COMMISSIONING = """detect:
  pipe:
    workspace_x0_m: [-0.75, 0.75]
    workspace_y0_m: [1.35, 2.4]
    forward_m: [1.2, 2.6]
"""


def measure_detection(tools, work, quick, failures, jobs=1, as_shipped=False):
    commission = None
    if not as_shipped:
        commission = os.path.join(work, "vision.yaml")
        with open(commission, "w") as f:
            f.write(COMMISSIONING)
    models = {}
    for R in (rigmod.rig_vga(), rigmod.rig_sxga()):
        path = os.path.join(work, f"true_{R.name.split()[0]}.yaml")
        with open(path, "w") as f:
            f.write(rigmod.model_yaml(R))
        models[R.name] = path
    tasks = [(i, quick, tools, work, models, commission) for i in range(len(_pairs(quick)))]
    if jobs > 1:
        import multiprocessing
        with multiprocessing.get_context("fork").Pool(jobs) as pool:
            outs = pool.map(_detect_one, tasks, chunksize=1)
    else:
        outs = [_detect_one(t) for t in tasks]
    results = [o[0] for o in outs]
    t_render = sum(o[2] for o in outs)
    with open(os.path.join(work, "detection_truth.jsonl"), "w") as tf:
        for o in outs:
            tf.write(o[1] + "\n")
    for res in results:
        if res.get("crash"):
            tag = "locate printed no JSON" if res["crash"].startswith("output") else "locate crashed"
            failures.append(f"{tag} on {res['key']} ({res['condition']}): {res['crash']}\n    {res['cmd']}")
    pairs = _pairs(quick)
    with open(os.path.join(work, "detection_results.jsonl"), "w") as f:
        for r in results:
            f.write(json.dumps(r) + "\n")
    for r in results:
        t = r["truth"]
        if not r["found"]:
            continue
        if t.get("expect") == "refusal":
            # a frame where the right answer is a refusal (two pipes, a pipe lighter than the deck)
            failures.append(f"grab point where a refusal is right ({t['why']}): {r['key']} ({r['condition']}) at "
                            f"{np.round(r['grab'], 4).tolist()}, {_off(r):.1f} mm from the nearest pipe's grab "
                            f"point, confidence {r['confidence']}\n    {r['cmd']}")
            continue
        if not t["pipe"]:
            failures.append(f"pipe reported on a frame without one: {r['key']} ({r['condition']}) at "
                            f"{np.round(r['grab'], 4).tolist()}, confidence {r['confidence']}\n    {r['cmd']}")
        elif not (r["err_mm"] is not None and r["err_mm"] <= WRONG_MM):
            failures.append(f"confident wrong result: {r['key']} ({r['condition']}, view {t.get('view')}, "
                            f"{t.get('knock', 'no knock')}) grab error {r['err_mm']:.1f} mm, confidence "
                            f"{r['confidence']:.2f}, diameter {r['diameter_mm'] or float('nan'):.1f} mm for a "
                            f"{1000 * t['diameter_m']:.1f} mm pipe\n    {r['cmd']}")
    return pairs, results, t_render


def _off(r):
    """How far a grab point is from the nearest pipe's true grab point (mm)."""
    v = r.get("err_nearest_mm", r.get("err_mm"))
    return float("nan") if v is None else v


def _refusal_right(r):
    return r["truth"].get("expect") == "refusal"


def _reason_short(s):
    if not s:
        return "?"
    m = re.search(r"\(([^)]*)\)", s)
    if m and re.fullmatch(r"[-+0-9., ]*", m.group(1)):
        s = s.split(":")[0]          # the parentheses hold coordinates ("more than one plausible pipe: (x, y) ...")
        m = None
    s = m.group(1) if m else s
    return s.split(",")[0].strip()[:70]


def detection_tables(results):
    out = []
    out.append("| condition | pairs | visible | found % of visible | mean / max grab error (mm) | "
               "results > 15 mm | false pipes (no pipe) | refusals (reasons) |")
    out.append("|:---|---:|---:|---:|---:|---:|---:|:---|")
    conds = []
    for r in results:
        if r["condition"] not in conds:
            conds.append(r["condition"])
    tot = dict(pairs=0, vis=0, found_vis=0, wrong=0, false=0, errs=[])
    for c in conds:
        rs = [r for r in results if r["condition"] == c]
        vis = [r for r in rs if r["truth"]["pipe"] and r["truth"].get("view") == "visible"
               and not _refusal_right(r)]
        found_vis = [r for r in vis if r["found"]]
        errs = [r["err_mm"] for r in rs if r["found"] and r["err_mm"] is not None and not _refusal_right(r)]
        wrong = [r for r in rs if r["found"] and r["truth"]["pipe"] and not (r["err_mm"] <= WRONG_MM)
                 and not _refusal_right(r)]
        false = [r for r in rs if r["found"] and not r["truth"]["pipe"]]
        nopipe = sum(1 for r in rs if not r["truth"]["pipe"])
        reasons = {}
        for r in rs:
            if not r["found"] and not r.get("crash"):
                k = _reason_short(r["reason"])
                reasons[k] = reasons.get(k, 0) + 1
        crashes = sum(1 for r in rs if r.get("crash"))
        rtext = "; ".join(f"{n}x {k}" for k, n in sorted(reasons.items(), key=lambda kv: -kv[1]))
        if crashes:
            rtext = f"**{crashes} crashed**; " + rtext
        fp = f"{pct(len(found_vis), len(vis))}" if vis else "-"
        em = f"{np.mean(errs):.1f} / {np.max(errs):.1f}" if errs else "-"
        out.append(f"| {c} | {len(rs)} | {len(vis)} | {fp} | {em} | {len(wrong)} | "
                   f"{f'{len(false)} of {nopipe}' if nopipe else '-'} | {rtext or '-'} |")
        tot["pairs"] += len(rs); tot["vis"] += len(vis); tot["found_vis"] += len(found_vis)
        tot["wrong"] += len(wrong); tot["false"] += len(false); tot["errs"] += errs
    em = f"{np.mean(tot['errs']):.1f} / {np.max(tot['errs']):.1f}" if tot["errs"] else "-"
    out.append(f"| **all** | {tot['pairs']} | {tot['vis']} | {pct(tot['found_vis'], tot['vis'])} | {em} | "
               f"{tot['wrong']} | {tot['false']} | |")
    ref = [r for r in results if _refusal_right(r)]
    if ref:
        out.append("")
        out.append("Frames where the right answer is a refusal (not in the counts above): a grab point "
                   "reported there is a must-hold failure.")
        out.append("")
        out.append("| condition | pairs | refused | grab points reported | off the nearest pipe's grab point (mm) | "
                   "confidence | refusals (reasons) |")
        out.append("|:---|---:|---:|---:|:---|:---|:---|")
        for c in [c for c in conds if any(r["condition"] == c for r in ref)]:
            rs = [r for r in ref if r["condition"] == c]
            got = [r for r in rs if r["found"]]
            reasons = {}
            for r in rs:
                if not r["found"] and not r.get("crash"):
                    k = _reason_short(r["reason"])
                    reasons[k] = reasons.get(k, 0) + 1
            rtext = "; ".join(f"{n}x {k}" for k, n in sorted(reasons.items(), key=lambda kv: -kv[1]))
            crashes = sum(1 for r in rs if r.get("crash"))
            if crashes:
                rtext = f"**{crashes} crashed**; " + rtext
            offs = ", ".join(f"{_off(r):.1f}" for r in got) or "-"
            confs = ", ".join(f"{r['confidence']:.2f}" if r.get("confidence") is not None else "?" for r in got) or "-"
            out.append(f"| {c} | {len(rs)} | {len(rs) - len(got) - crashes} | {len(got)} | {offs} | {confs} | "
                       f"{rtext or '-'} |")
    # by the contrast actually rendered, over every visible pipe of a camera not knocked
    out.append("")
    out.append("| contrast pipe to deck (DN, left image) | visible pipes | found % | mean / max grab error (mm) |")
    out.append("|:---|---:|---:|---:|")
    bins = [(0, 15), (15, 25), (25, 40), (40, 70), (70, 256)]
    for lo, hi in bins:
        rs = [r for r in results if r["truth"]["pipe"] and r["truth"].get("view") == "visible"
              and "knock" not in r["truth"] and lo <= r["truth"].get("contrast_dn", -1) < hi and not _refusal_right(r)]
        if not rs:
            continue
        errs = [r["err_mm"] for r in rs if r["found"]]
        em = f"{np.mean(errs):.1f} / {np.max(errs):.1f}" if errs else "-"
        out.append(f"| {lo}-{hi if hi < 256 else 255} | {len(rs)} | {pct(len(errs), len(rs))} | {em} |")
    # by the reach of the grab point (the robot reaches 1.3-2.4 m: d2 0.3-1.4 m plus a3 = 1 m)
    out.append("")
    out.append("| grab point's distance from the base (m) | visible pipes | found % | refusals 'outside the workspace' |")
    out.append("|:---|---:|---:|---:|")
    for lo, hi in ((1.3, 1.7), (1.7, 2.0), (2.0, 2.2), (2.2, 2.4)):
        rs = [r for r in results if r["truth"]["pipe"] and r["truth"].get("view") == "visible"
              and "knock" not in r["truth"] and lo <= math.hypot(*r["truth"]["grab"][:2]) < hi and not _refusal_right(r)]
        if not rs:
            continue
        ws = sum(1 for r in rs if not r["found"] and "workspace" in (r["reason"] or ""))
        out.append(f"| {lo:.1f}-{hi:.1f} | {len(rs)} | {pct(sum(r['found'] for r in rs), len(rs))} | {ws} |")
    return "\n".join(out)


def pct(a, b):
    return f"{100.0 * a / b:.0f} %" if b else "-"


# ---------------------------------------------------------------- calibration
def solve_options(tools):
    """What `tdh-calib solve` offers, read from its help: methods, arm-term switch, reference, hold-out."""
    rc, out, err, _ = run([tools["calib"], "solve", "--help"], timeout=30)
    h = out + err
    methods = []
    m = re.search(r"--method\s+\S*?\{([^}]*)\}", h)
    if m:
        methods = [x.strip() for x in m.group(1).split(",") if x.strip()]
    else:
        body = h.split("--method", 1)[1] if "--method" in h else h
        methods = [n for n in ("dlt", "sdlt", "refined") if re.search(rf"\b{n}\b", body)]
    opts = dict(methods=[x for x in dict.fromkeys(methods) if x != "auto"], help=h)
    opts["auto"] = "auto" in h
    flag = lambda pat: (re.search(pat, h) or [None])[0]
    opts["no_arm"] = flag(r"--no-arm[-\w]*") or flag(r"--no-sag[-\w]*")
    opts["reference"] = flag(r"--reference\b")
    opts["holdout"] = flag(r"--holdout\b")
    opts["sag_ref"] = flag(r"--sag-reference-d2\b")
    opts["size"] = bool(re.search(r"--width\b", h) and re.search(r"--height\b", h))
    return opts


def sample_columns(opts):
    # the schema the box itself writes (docs/operations.md): the tdh-calib columns, d2 for the arm
    # term, and frame, led, theta3, time
    return list(SAMPLE_COLUMNS) + ["d2", "theta3", "frame", "led", "time"]


def measure_calibration(tools, work, quick, failures):
    opts = solve_options(tools)
    cols = sample_columns(opts)
    full = [("A", s) for s in calibset.SHAPES] + [("B", "none"), ("B", "combined")]
    # Each set has the seed of its place in the full run, so the short set's
    # sets are the full set's own.
    plans = [("A", "none"), ("A", "combined"), ("A", "backlash")] if quick else full
    rigs = {"A": rigmod.rig_vga(), "B": rigmod.rig_sxga()}
    rows_out = []
    for rk, shape in plans:
        ri = full.index((rk, shape))
        R = rigs[rk]
        d = os.path.join(work, f"calib_{rk}_{shape}")
        os.makedirs(d, exist_ok=True)
        fit, hold, truth = calibset.sample_set(R, shape, seed=500 + ri)
        ref = calibset.reference_set(R, shape, seed=500 + ri)
        val = calibset.validation_set(R, seed=500 + ri)
        paths = {k: os.path.join(d, f"{k}.csv") for k in ("samples", "holdout", "reference", "validation")}
        calibset.write_csv(paths["samples"], fit, cols)
        calibset.write_csv(paths["holdout"], hold, cols)
        calibset.write_csv(paths["reference"], ref, SAMPLE_COLUMNS + ["d2", "theta3"])
        calibset.write_csv(paths["validation"], val, SAMPLE_COLUMNS)
        calibset.write_csv(os.path.join(d, "true_leds.csv"), truth, ["frame", "led", "x0", "y0", "z0", "holdout"])
        with open(os.path.join(d, "true_model.yaml"), "w") as f:
            f.write(rigmod.model_yaml(R))
        th = np.array([v["theta1"] for v in val])
        uvl = np.array([[v["xl"], v["yl"]] for v in val])
        uvr = np.array([[v["xr"], v["yr"]] for v in val])
        p_true = np.array([[v["x0"], v["y0"], v["z0"]] for v in val])

        def errors(tri):
            p0 = np.array([rigmod.to_base(tri[i:i + 1], th[i])[0] for i in range(len(th))])
            e = np.linalg.norm(p0 - p_true, axis=1) * 1000
            return e

        oracle = errors(rigmod.triangulate(R, uvl, uvr))
        entry = dict(rig=R.name, shape=shape, samples=len(fit), oracle=oracle, runs=[])
        variants = []
        for m in opts["methods"]:
            variants.append((m, []))
            if m == "refined" and opts["sag_ref"]:
                # the service's arm term: zero at the joint's full extension
                variants.append((m + " with the box's arm term (zero at d2 = 1.4 m)", [opts["sag_ref"], "1.4"]))
            if m == "refined" and opts["no_arm"]:
                variants.append((m + " no arm term", [opts["no_arm"]]))
            if opts["reference"]:
                variants.append((m + " + reference", [opts["reference"], paths["reference"]]))
        if opts["auto"]:
            # The box proposes the candidate the evidence favours after its in-situ
            # calibration (docs/operations.md, CALIB_DONE), as --method auto does.
            variants.append(("auto: the box's choice (arm term zero at d2 = 1.4 m)",
                             [opts["sag_ref"], "1.4"] if opts["sag_ref"] else []))
        for name, extra in variants:
            method = name.split()[0].rstrip(":")
            out_model = os.path.join(d, re.sub(r"\W+", "_", name) + ".yaml")
            cmd = [tools["calib"], "solve", "--method", method, "--samples", paths["samples"], "--out", out_model]
            if opts["holdout"]:
                cmd += [opts["holdout"], paths["holdout"]]
            if opts["size"]:
                cmd += ["--width", str(R.left.width), "--height", str(R.left.height)]
            cmd += extra
            rc, out, err, dt = run(cmd, timeout=600)
            run_entry = dict(name=name, rc=rc, time_s=dt, cmd=" ".join(cmd), out=out, err=err)
            if crashed(rc):
                failures.append(f"tdh-calib solve crashed ({rk} {shape} {name}): exit {rc} {err.strip()[-300:]}\n"
                                f"    {run_entry['cmd']}")
            elif rc == 0 and os.path.exists(out_model):
                try:
                    mdl = modelfile.Model(out_model)
                    run_entry["arm"] = modelfile.arm_term(mdl.doc)
                    run_entry["eval_mae_mm"] = _eval_mae(tools, out_model, paths["validation"])
                    if mdl.method in modelfile.METHODS:
                        e = errors(mdl.triangulate_torso(uvl, uvr))
                    else:
                        # a model kind we do not triangulate ourselves: the product's eval gives the figures
                        e = _eval_errors(tools, out_model, paths["validation"])
                        run_entry["by_eval"] = True
                    run_entry["errors"] = e
                    if not np.all(np.isfinite(e)):
                        failures.append(f"model of {rk} {shape} {name} gives NaN on validation points\n"
                                        f"    {run_entry['cmd']}")
                except Exception as ex:  # a model file we cannot read is a finding, not a crash of ours
                    run_entry["read_error"] = str(ex)
            run_entry["proposed"] = _proposal(out + err)
            entry["runs"].append(run_entry)
        entry["eval"] = _eval_oracle(tools, d, paths["validation"])
        _check_proposal(entry, failures)
        rows_out.append(entry)
    return opts, rows_out


# The box's proposal (auto) against the best of every method solved without
# a survey (the box's candidates and the arm term at the sweep's own d2), on
# the true positions: the target is 1.03; beyond this bound the choice
# is not a close call but a wrong one.
PROPOSAL_MAX_OVER_BEST = 1.10


def _check_proposal(entry, failures):
    runs = {r["name"]: r for r in entry["runs"] if "errors" in r and not r.get("by_eval")}
    auto = next((r for n, r in runs.items() if n.startswith("auto")), None)
    cands = {n: r["errors"].mean() for n, r in runs.items()
             if not n.startswith("auto") and "reference" not in n and not n.startswith("affine")}
    asked = next((r for r in entry["runs"] if r["name"].startswith("auto")), None)
    if asked is not None and auto is None:
        failures.append(f"the box's proposal for {entry['rig'].split()[0]} {entry['shape']} was not measured: "
                        f"exit {asked['rc']} {(asked.get('read_error') or asked['err'].strip())[-200:]}")
        return
    if auto is None or not cands:
        return
    best_name = min(cands, key=cands.get)
    ratio = auto["errors"].mean() / cands[best_name]
    entry["proposal_over_best"] = (ratio, best_name)
    if ratio > PROPOSAL_MAX_OVER_BEST:
        failures.append(f"the box's proposal for {entry['rig'].split()[0]} {entry['shape']} is {ratio:.2f}x the best "
                        f"candidate ({best_name}) on the true positions (bound {PROPOSAL_MAX_OVER_BEST}): "
                        f"{auto.get('proposed') or '?'}")


def _proposal(text):
    m = re.search(r"^chosen [^\n]*", text, re.M) or re.search(r"(propos\w*|recommend\w*|best)[^\n]*", text, re.I)
    return m.group(0).strip()[:90] if m else None


def _eval_mae(tools, model, validation):
    """The product's own figure (tdh-calib eval --json) on the same true positions, as a cross-check."""
    rc, out, err, _ = run([tools["calib"], "eval", "--model", model, "--samples", validation, "--json"], timeout=120)
    try:
        return 1000.0 * float(json.loads(out)["mae_ed_m"])
    except (ValueError, KeyError, TypeError):
        return None


def _eval_errors(tools, model, validation):
    """Per-point errors are not printed by eval: a two-value stand-in (mean, max) from its JSON."""
    rc, out, err, _ = run([tools["calib"], "eval", "--model", model, "--samples", validation, "--json"], timeout=120)
    js = json.loads(out)
    return np.array([1000.0 * js["mae_ed_m"]] * 2 + [1000.0 * js["max_ed_m"]]) if js.get("max_ed_m") else \
        np.array([1000.0 * js["mae_ed_m"]])


def _eval_oracle(tools, d, validation):
    """tdh-calib eval of the true model on the validation points: shows the file is read as we mean it."""
    return _eval_mae(tools, os.path.join(d, "true_model.yaml"), validation)


def calibration_tables(opts, entries):
    out = ["| rig | arm error | samples | oracle mean / max (mm) | " +
           " | ".join(sorted({r['name'] for e in entries for r in e['runs']}, key=_vorder)) + " |"]
    names = sorted({r['name'] for e in entries for r in e['runs']}, key=_vorder)
    out.append("|:---|:---|---:|---:|" + "---:|" * len(names))
    for e in entries:
        o = e["oracle"]
        cells = []
        for n in names:
            r = next((x for x in e["runs"] if x["name"] == n), None)
            if r is None:
                cells.append("-")
            elif "errors" in r:
                er = r["errors"]
                mean = er[0] if r.get("by_eval") else er.mean()
                cells.append(f"{mean:.2f} / {er.max():.1f} ({100 * mean / o.mean():.0f} %)"
                             + (" (eval)" if r.get("by_eval") else ""))
            elif crashed(r["rc"]):
                cells.append("**crash**")
            else:
                cells.append(f"refused: {(r['err'].strip().splitlines() or ['?'])[-1][:60]}")
        out.append(f"| {e['rig']} | {e['shape']} | {e['samples']} | {o.mean():.2f} / {o.max():.1f} | " +
                   " | ".join(cells) + " |")
    props = [(e["rig"], e["shape"], r["name"], r["proposed"]) for e in entries for r in e["runs"] if r["proposed"]]
    arms = [(e["rig"], e["shape"], r["name"], r.get("arm")) for e in entries for r in e["runs"]
            if r.get("arm") and r["arm"] != "-"]
    text = "\n".join(out)
    text += ("\n\nCells: mean / max Euclidean error on the true validation positions (mm) and the mean "
             "as a percentage of the oracle's (the true rig triangulating the same noisy pixels).")
    if props:
        text += "\n\nWhat the tool proposes:\n" + "\n".join(f"- {a} {b} {c}: {d}" for a, b, c, d in props)
    else:
        text += ("\n\n`tdh-calib solve` proposes no model by itself (the method is an argument); the box "
                 "proposes one after an in-situ calibration (docs/operations.md), which is not run here.")
    pob = [(e["rig"], e["shape"]) + e["proposal_over_best"] for e in entries if "proposal_over_best" in e]
    if pob:
        text += ("\n\nThe box's proposal (auto) over the best method solved without a survey, on the true positions:\n" +
                 "\n".join(f"- {a} {b}: {r:.3f} (best: {n})" for a, b, r, n in pob))
    if arms:
        text += "\n\nArm terms estimated:\n" + "\n".join(f"- {a} {b} {c}: {d}" for a, b, c, d in arms)
    return text


def _vorder(n):
    base = ["dlt", "sdlt", "affine", "refined"]
    b = n.split()[0]
    return (base.index(b) if b in base else 9, n)


# ---------------------------------------------------------------- main
def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    src = os.path.dirname(os.path.dirname(HERE))
    ap.add_argument("--build", default=os.path.join(src, "build", "release"))
    ap.add_argument("--vision", help="tdh-vision binary (default: BUILD/app/tdh-vision/tdh-vision)")
    ap.add_argument("--calib", help="tdh-calib binary (default: BUILD/app/tdh-calib/tdh-calib)")
    ap.add_argument("--quick", action="store_true", help="the short set the ctest runs")
    ap.add_argument("--keep", help="write the set here and keep it (default: a temporary directory)")
    ap.add_argument("--check", choices=("crash", "all"),
                    help="exit 1 when a tool crashes (crash) or when any must-hold property fails (all)")
    ap.add_argument("--jobs", type=int, default=1, help="pairs rendered and located in parallel")
    ap.add_argument("--skip-calibration", action="store_true")
    ap.add_argument("--skip-detection", action="store_true")
    ap.add_argument("--as-shipped", action="store_true",
                    help="locate with the shipped defaults (the default world's workspace, the 73 mm job) instead "
                         "of the box commissioned for these rigs and told each pair's pipe size")
    a = ap.parse_args()
    tools = dict(vision=a.vision or os.path.join(a.build, "app", "tdh-vision", "tdh-vision"),
                 calib=a.calib or os.path.join(a.build, "app", "tdh-calib", "tdh-calib"))
    for k, v in tools.items():
        if not os.access(v, os.X_OK):
            print(f"measure.py: {v}: not built (tdh-{k})", file=sys.stderr)
            return 2
    tmp = None
    if a.keep:
        work = a.keep
        os.makedirs(work, exist_ok=True)
    else:
        tmp = tempfile.TemporaryDirectory(prefix="tdh-independent-")
        work = tmp.name
    failures = []
    t0 = time.monotonic()
    rev = subprocess.run(["git", "-C", src, "log", "-1", "--format=%h"], capture_output=True, text=True).stdout
    code = subprocess.run(["git", "-C", src, "log", "-1", "--format=%h %cd", "--date=format:%H:%M",
                           "--", "vision", "app/tdh-vision", "app/tdh-calib", "app/common"],
                          capture_output=True, text=True).stdout
    print(f"# Independent test set: {'quick' if a.quick else 'full'} run on {rev.strip()} "
          f"(detector and solver last changed in {code.strip() or '?'})\n")
    if not a.skip_detection:
        pairs, results, t_render = measure_detection(tools, work, a.quick, failures, a.jobs, a.as_shipped)
        print("## Detection (`tdh-vision locate` with the true model" +
              (", the shipped defaults)\n" if a.as_shipped else
               ", commissioned for the rigs' workspace and told each pipe's size)\n"))
        print(detection_tables(results))
        lt = [r["time_s"] for r in results]
        print(f"\n{len(results)} pairs rendered in {t_render:.1f} s CPU; locate {np.mean(lt):.2f} s CPU a pair "
              f"(max {np.max(lt):.2f} s).\n")
    if not a.skip_calibration:
        opts, entries = measure_calibration(tools, work, a.quick, failures)
        print("## Calibration (`tdh-calib solve`, errors on true positions)\n")
        print(f"Methods offered: {', '.join(opts['methods']) or 'none found'}; arm switch: "
              f"{opts['no_arm'] or '-'}; reference: {opts['reference'] or 'not offered'}; "
              f"hold-out: {opts['holdout'] or '-'}\n")
        print(calibration_tables(opts, entries))
        worst = 0.0
        for e in entries:
            for r in e["runs"]:
                if "errors" in r and r.get("eval_mae_mm") and not r.get("by_eval"):
                    worst = max(worst, abs(r["eval_mae_mm"] / r["errors"].mean() - 1))
        ev = [f"{e['rig'].split()[0]} {e['shape']}: {e['eval']:.2f} mm" for e in entries if e["eval"] is not None]
        print(f"\nCross-checks: `tdh-calib eval` of the true model on the validation points gives the oracle's "
              f"mean ({'; '.join(ev[:3])}{' ...' if len(ev) > 3 else ''}); `eval` of every solved model is within "
              f"{100 * worst:.1f} % of our own triangulation through the model file.")
    print(f"\nRun time {time.monotonic() - t0:.0f} s (wall). Set in {work if a.keep else 'a temporary directory'}.")
    if failures:
        print("\n## Must-hold failures\n")
        for f in failures:
            print(f"- {f}")
    else:
        print("\nNo crash, no result further than 15 mm from the truth, no pipe on a frame without one, "
              "no grab point where a refusal is right.")
    if tmp:
        tmp.cleanup()
    if a.check == "all" and failures:
        return 1
    if a.check == "crash" and any(f.startswith(CRASH_PREFIXES) for f in failures):
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
