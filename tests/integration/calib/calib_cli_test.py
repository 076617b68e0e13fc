#!/usr/bin/python3
"""Runs the real tdh-calib binary and checks what a user relies on: exit
status 0 on success and 2 on bad input or usage, an error message that names
the file and the line (or key), and no output file written on failure.

usage: calib_cli_test.py TDH_CALIB SOURCE_DIR CASE
"""
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile

BIN, SRC, CASE = sys.argv[1], sys.argv[2], sys.argv[3]
SCENARIO = os.path.join(SRC, "config", "scenarios", "default.yaml")
HEADER = "x0,y0,z0,theta1,xl,yl,xr,yr"


def run(*args):
    p = subprocess.run([BIN, *args], capture_output=True, text=True, timeout=100)
    return p.returncode, p.stdout, p.stderr


def check(cond, what):
    if not cond:
        print("FAIL:", what)
        sys.exit(1)
    print("ok:", what)


def synth(tmp, *extra):
    data = os.path.join(tmp, "data")
    rc, out, err = run("synth", "--scenario", SCENARIO, "--out", data, "--samples", "800", "--holdout", "200",
                       "--validation-samples", "200", *extra)
    check(rc == 0, "synth exits 0 (%s)" % err.strip())
    return data


def read_lines(path):
    with open(path) as f:
        return f.read().splitlines()


def write(path, text):
    with open(path, "w") as f:
        f.write(text)
    return path


def expect_solve_fails(tmp, csv, *needles, method="dlt"):
    out = os.path.join(tmp, "model.yaml")
    rc, _, err = run("solve", "--samples", csv, "--method", method, "--out", out)
    check(rc == 2, "solve on %s exits 2 (got %d)" % (os.path.basename(csv), rc))
    for n in (csv,) + needles:
        check(n in err, "message names %r: %s" % (n, err.strip()))
    check(not os.path.exists(out), "no model written for %s" % os.path.basename(csv))
    check(not any(f.startswith(".model.yaml") for f in os.listdir(tmp)), "no temporary file left")


def case_synth_solve_eval(tmp):
    data = synth(tmp)
    for f in ("calib.csv", "holdout.csv", "val_R1.csv", "val_R2.csv", "val_R3.csv", "dist.yaml", "truth.yaml",
              "data.yaml"):
        check(os.path.exists(os.path.join(data, f)), "synth wrote " + f)
    calib = read_lines(os.path.join(data, "calib.csv"))
    check(calib[0].startswith(HEADER), "calib.csv starts with the fixed header")
    check(len(calib) == 801, "calib.csv has the 800 requested rows")
    # Deterministic for a seed.
    again = os.path.join(tmp, "again")
    run("synth", "--scenario", SCENARIO, "--out", again, "--samples", "800", "--holdout", "200",
        "--validation-samples", "200")
    check(read_lines(os.path.join(again, "calib.csv")) == calib, "synth is deterministic for the same seed")
    for method in ("dlt", "sdlt", "refined"):
        model = os.path.join(tmp, method + ".yaml")
        args = ["solve", "--samples", os.path.join(data, "calib.csv"), "--method", method, "--out", model,
                "--holdout", os.path.join(data, "holdout.csv")]
        rc, out, err = run(*args)
        check(rc == 0, "solve %s exits 0 (%s)" % (method, err.strip()))
        text = read_lines(model)
        check("format: 1" in text and ("method: " + method) in text, "model file has format 1 and the method")
        rc, out, err = run("eval", "--model", model, "--samples", os.path.join(data, "val_R2.csv"), "--json")
        check(rc == 0, "eval --json exits 0")
        fig = json.loads(out)
        check(list(fig.keys()) == ["n", "mae_x_m", "mae_y_m", "mae_z_m", "mae_ed_m", "std_ed_m", "max_x_m",
                                   "max_y_m", "max_z_m", "max_ed_m", "rms_reproj_px"], "eval --json keys")
        check(fig["n"] == 200 and 0.0 < fig["mae_ed_m"] < 0.02, "%s: mean error %.4f m over 200 points" %
              (method, fig["mae_ed_m"]))
    rc, _, err = run("solve", "--samples", os.path.join(data, "calib.csv"), "--method", "sdlt", "--distortion",
                     os.path.join(data, "dist.yaml"), "--out", os.path.join(tmp, "sdlt_c.yaml"))
    check(rc == 0, "solve sdlt with --distortion exits 0 (%s)" % err.strip())
    check("distortion_correction:" in read_lines(os.path.join(tmp, "sdlt_c.yaml")), "model carries the correction")


def case_bad_samples(tmp):
    data = synth(tmp)
    rows = read_lines(os.path.join(data, "calib.csv"))
    good = "\n".join(",".join(r.split(",")[:8]) for r in rows) + "\n"
    lines = good.splitlines()
    expect_solve_fails(tmp, write(os.path.join(tmp, "empty.csv"), ""), "empty file")
    expect_solve_fails(tmp, write(os.path.join(tmp, "header.csv"), HEADER + "\n"), "no data rows")
    expect_solve_fails(tmp, write(os.path.join(tmp, "trunc.csv"), good[: len(good) - 30]), "truncated",
                       "line %d" % len(lines))
    nan = lines[:]
    f = nan[5].split(",")
    f[4] = "nan"
    nan[5] = ",".join(f)
    expect_solve_fails(tmp, write(os.path.join(tmp, "nan.csv"), "\n".join(nan) + "\n"), "line 6", "'xl'")
    txt = lines[:]
    f = txt[9].split(",")
    f[1] = "one.five"
    txt[9] = ",".join(f)
    expect_solve_fails(tmp, write(os.path.join(tmp, "text.csv"), "\n".join(txt) + "\n"), "line 10",
                       "got 'one.five'")
    missing = [",".join(r.split(",")[:7]) for r in lines]
    expect_solve_fails(tmp, write(os.path.join(tmp, "missing.csv"), "\n".join(missing) + "\n"), "line 1",
                       "missing column 'yr'")
    count = lines[:]
    count[20] += ",7"
    expect_solve_fails(tmp, write(os.path.join(tmp, "count.csv"), "\n".join(count) + "\n"), "line 21",
                       "expected 8 fields")


def case_degenerate(tmp):
    data = synth(tmp)
    rows = read_lines(os.path.join(data, "calib.csv"))
    head = rows[0].split(",")
    led = head.index("led")
    # One LED height only: the points span no volume (thesis eq. 3-21 fails).
    single = [rows[0]] + [r for r in rows[1:] if r.split(",")[led] == "0"]
    expect_solve_fails(tmp, write(os.path.join(tmp, "single.csv"), "\n".join(single) + "\n"), "height")
    expect_solve_fails(tmp, write(os.path.join(tmp, "five.csv"), "\n".join(rows[:6]) + "\n"), "only 5")
    # The LED positions mirrored behind the torso (y0 -> -y0): a DLT fits them
    # exactly with mirrored cameras, which puts every point behind a camera.
    mirrored = [rows[0]]
    for r in rows[1:]:
        f = r.split(",")
        f[1] = repr(-float(f[1]))
        mirrored.append(",".join(f))
    expect_solve_fails(tmp, write(os.path.join(tmp, "behind.csv"), "\n".join(mirrored) + "\n"), "behind a camera",
                       "line 2")


def case_failed_solve_keeps_model(tmp):
    data = synth(tmp)
    model = os.path.join(tmp, "active.yaml")
    rc, _, _ = run("solve", "--samples", os.path.join(data, "calib.csv"), "--method", "dlt", "--out", model)
    check(rc == 0, "first solve exits 0")
    before = open(model).read()
    bad = write(os.path.join(tmp, "bad.csv"), HEADER + "\n1,2,3\n")
    for method in ("dlt", "sdlt", "refined"):
        rc, _, err = run("solve", "--samples", bad, "--method", method, "--out", model)
        check(rc == 2 and "line 2" in err, "failed %s solve exits 2 naming the line" % method)
        check(open(model).read() == before, "the previous model is untouched after a failed %s solve" % method)
    check(sorted(os.listdir(tmp)) == ["active.yaml", "bad.csv", "data"], "no temporary files")


def case_affine(tmp):
    """The weak-perspective model of thesis 6.1.6: solved, evaluated and
    refused like the other linear models."""
    data = synth(tmp)
    calib = os.path.join(data, "calib.csv")
    model = os.path.join(tmp, "affine.yaml")
    rc, out, err = run("solve", "--samples", calib, "--method", "affine", "--out", model, "--holdout",
                       os.path.join(data, "holdout.csv"))
    check(rc == 0, "solve affine exits 0 (%s)" % err.strip())
    check("affine model from 800 samples" in out, "solve reports the method and the samples: " + out.strip())
    text = read_lines(model)
    check("method: affine" in text and "  A_left:" in text and "  A_right:" in text, "model file holds A_left, A_right")
    rows = [l for l in text if l.startswith("    - [")]
    check(len(rows) == 4 and all(l.count(",") == 3 for l in rows), "two rows of four numbers per camera")
    figures = {}
    for method in ("affine", "dlt"):
        m = os.path.join(tmp, method + "_eval.yaml")
        if method == "affine":
            m = model
        else:
            rc, _, err = run("solve", "--samples", calib, "--method", "dlt", "--out", m)
            check(rc == 0, "solve dlt exits 0 (%s)" % err.strip())
        rc, out, err = run("eval", "--model", m, "--samples", os.path.join(data, "val_R2.csv"), "--json")
        check(rc == 0, "eval --json of the %s model exits 0 (%s)" % (method, err.strip()))
        figures[method] = json.loads(out)
    check(figures["affine"]["n"] == 200, "every validation point is triangulated by the affine model")
    check(figures["dlt"]["mae_ed_m"] < figures["affine"]["mae_ed_m"],
          "the DLT beats the affine model on R2 (%.4f m against %.4f m)" %
          (figures["dlt"]["mae_ed_m"], figures["affine"]["mae_ed_m"]))
    rc, out, err = run("eval", "--model", model, "--samples", os.path.join(data, "val_R2.csv"))
    check(rc == 0 and "(affine)" in out, "eval prints the method: " + out.strip().splitlines()[0])
    rc, _, err = run("solve", "--samples", calib, "--method", "affine", "--distortion",
                     os.path.join(data, "dist.yaml"), "--out", os.path.join(tmp, "affine_c.yaml"))
    check(rc == 0, "solve affine with --distortion exits 0 (%s)" % err.strip())
    check("distortion_correction:" in read_lines(os.path.join(tmp, "affine_c.yaml")), "model carries the correction")

    # Bad input: as the other methods, exit 2, the file and the line or cause named, nothing written.
    lines = read_lines(calib)
    expect_solve_fails(tmp, write(os.path.join(tmp, "three.csv"), "\n".join(lines[:4]) + "\n"), "only 3",
                       "at least 4", method="affine")
    led = lines[0].split(",").index("led")
    single = [lines[0]] + [r for r in lines[1:] if r.split(",")[led] == "0"]
    expect_solve_fails(tmp, write(os.path.join(tmp, "single.csv"), "\n".join(single) + "\n"), "height",
                       method="affine")
    nan = lines[:]
    f = nan[5].split(",")
    f[6] = "nan"
    nan[5] = ",".join(f)
    expect_solve_fails(tmp, write(os.path.join(tmp, "nan.csv"), "\n".join(nan) + "\n"), "line 6", "'xr'",
                       method="affine")
    bad = write(os.path.join(tmp, "bad.csv"), HEADER + "\n1,2,3\n")
    expect_solve_fails(tmp, bad, "line 2", method="affine")

    # A model file with a degenerate camera is refused by eval, naming the key.
    flat = open(model).read().splitlines()
    a = flat.index("  A_left:")
    flat[a + 2] = flat[a + 1]
    bad_model = write(os.path.join(tmp, "flat.yaml"), "\n".join(flat) + "\n")
    rc, _, err = run("eval", "--model", bad_model, "--samples", os.path.join(data, "val_R1.csv"))
    check(rc == 2 and bad_model in err and "affine.A_left: degenerate affine camera" in err,
          "eval refuses a degenerate affine camera: " + err.strip())


def case_usage(tmp):
    data = synth(tmp)
    calib = os.path.join(data, "calib.csv")
    out = os.path.join(tmp, "m.yaml")
    for args, what in (
        (["solve", "--samples", calib, "--method", "bundle", "--out", out], "unknown method"),
        (["solve", "--method", "dlt", "--out", out], "missing --samples"),
        (["solve", "--samples", calib, "--method", "refined", "--distortion", os.path.join(data, "dist.yaml"),
          "--out", out], "--distortion with refined"),
        (["frobnicate"], "unknown subcommand"),
        ([], "no subcommand"),
    ):
        rc, _, err = run(*args)
        check(rc == 2, "%s exits 2 (got %d)" % (what, rc))
        check(err.strip() != "", "%s prints a message" % what)
        check(not os.path.exists(out), "%s writes nothing" % what)
    rc, out_text, _ = run("solve", "--help")
    check(rc == 0 and "--method" in out_text, "solve --help exits 0 and lists --method")


def case_bad_model(tmp):
    data = synth(tmp)
    truth = open(os.path.join(data, "truth.yaml")).read()
    bad = write(os.path.join(tmp, "bad_model.yaml"), truth.replace("    fy:", "    fyy:", 1))
    rc, _, err = run("eval", "--model", bad, "--samples", os.path.join(data, "val_R1.csv"))
    check(rc == 2, "eval with a bad model exits 2")
    check(bad in err and "refined.left.fyy: unknown key" in err, "message names the key: " + err.strip())
    bad = write(os.path.join(tmp, "bad_dist.yaml"), "format: 1\nleft: {fx: 875, fy: 875, cx: 319.5, cy: 239.5, "
                "k1: 0.01, k2: 0}\nright: {fx: 875, fy: 875, cx: 319.5, cy: 239.5, k1: lots, k2: 0}\n")
    out = os.path.join(tmp, "m.yaml")
    rc, _, err = run("solve", "--samples", os.path.join(data, "calib.csv"), "--method", "dlt", "--distortion", bad,
                     "--out", out)
    check(rc == 2 and "right.k1" in err and bad in err, "bad distortion file names the key: " + err.strip())
    check(not os.path.exists(out), "nothing written with a bad distortion file")


def case_bad_scenario(tmp):
    scen = write(os.path.join(tmp, "scen.yaml"), open(SCENARIO).read().replace("pixel_sigma_px: 0.15",
                                                                                 "pixel_sigma_px: -1"))
    out = os.path.join(tmp, "data")
    rc, _, err = run("synth", "--scenario", scen, "--out", out)
    check(rc == 2 and "world.noise.pixel_sigma_px" in err and scen in err, "bad scenario names the key: " +
          err.strip())
    check(not os.path.exists(out), "no output directory for a bad scenario")


def case_choice_and_reference(tmp):
    data = synth(tmp, "--arm-error", "quadratic_d2", "--arm-error-size", "0.025")
    calib = os.path.join(data, "calib.csv")
    ref = os.path.join(data, "reference.csv")
    rows = read_lines(ref)
    check(rows[0].startswith(HEADER + ",d2,theta3"), "reference.csv has the samples schema plus d2 and theta3")
    check(len(rows) == 1 + 8 * 4, "reference.csv: 8 poses x 4 LEDs (got %d rows)" % (len(rows) - 1))

    # Without a survey: the choice and its reason in the output and the model file.
    model = os.path.join(tmp, "auto.yaml")
    rc, out, err = run("solve", "--samples", calib, "--method", "auto", "--out", model)
    check(rc == 0, "solve --method auto exits 0 (%s)" % err.strip())
    for name in ("dlt", "sdlt", "refined", "refined_arm"):
        check(("  " + name + " ") in out, "every candidate's evidence is printed: " + name)
    text = open(model).read()
    check("choice:\n  candidate: " in text and "reason: \"" in text, "the model file names the choice and why")

    # A twist of the gripper arm: the evidence chooses a linear model, whose
    # file and summary carry its own fit's figures (they were 0 samples'
    # worth: "0 inliers, reprojection RMS 0.000 px").
    tw = os.path.join(tmp, "twist")
    os.makedirs(tw)
    tdata = synth(tw, "--arm-error", "twist_theta3", "--arm-error-size", "0.01")
    model = os.path.join(tw, "auto.yaml")
    rc, out, err = run("solve", "--samples", os.path.join(tdata, "calib.csv"), "--method", "auto", "--out", model)
    check(rc == 0, "solve --method auto on the twist exits 0 (%s)" % err.strip())
    chosen = re.search(r"^chosen (\w+):", out, re.M)
    check(chosen is not None and chosen.group(1) in ("dlt", "sdlt"), "the twist chooses a linear model: %r" % out[-300:])
    if chosen:
        check((chosen.group(1) + " (chosen by --method auto) model from 800 samples (800 inliers)") in out,
              "the summary names the chosen method and its samples: " + out.strip().splitlines()[-1])
    fig = re.search(r"figures:\n  samples: (\d+)\n  rms_reproj_px: ([0-9.e+-]+)\n  inliers: (\d+)", open(model).read())
    check(fig is not None and int(fig.group(1)) == 800 and int(fig.group(3)) == 800 and 0.05 < float(fig.group(2)) < 5,
          "the model file records the linear fit's figures: %r" % ((fig.groups() if fig else None),))

    # With the survey: the polynomial, and the accuracy at the reference points.
    model = os.path.join(tmp, "ref.yaml")
    rc, out, err = run("solve", "--samples", calib, "--method", "auto", "--reference", ref, "--out", model,
                       "--holdout", os.path.join(data, "holdout.csv"))
    check(rc == 0, "solve --reference exits 0 (%s)" % err.strip())
    check("arm_polynomial:" in open(model).read(), "the model file carries the surveyed arm error")
    check("reference points: mean error" in out, "solve prints the reference-point accuracy: " + out.strip())
    rc, out, err = run("eval", "--model", model, "--reference", ref, "--json")
    check(rc == 0, "eval --reference exits 0 (%s)" % err.strip())
    fig = json.loads(out)
    check(fig["n"] == 32 and fig["mae_ed_m"] < 0.005,
          "reference points within 5 mm on average with the survey (%.2f mm)" % (fig["mae_ed_m"] * 1000))

    def refused(csv, *needles):
        out = os.path.join(tmp, "refused.yaml")
        rc, _, err = run("solve", "--samples", calib, "--method", "refined", "--reference", csv, "--out", out)
        check(rc == 2, "a bad reference exits 2 (%s)" % os.path.basename(csv))
        for n in (csv,) + needles:
            check(n in err, "message names %r: %s" % (n, err.strip()))
        check(not os.path.exists(out), "no model written for a refused reference")

    # Too few poses: five of the eight.
    refused(write(os.path.join(tmp, "five.csv"), "\n".join(rows[:1 + 5 * 4]) + "\n"), "5 reference poses",
            "at least 6")
    # Poses that do not constrain the polynomial: eight distinct poses on one
    # line of the sector, where d2 and theta3 move together.
    head = rows[0].split(",")
    i_d2, i_t3, i_x0 = head.index("d2"), head.index("theta3"), head.index("x0")
    poses, line = [], [rows[0]]
    for r in rows[1:]:
        f = r.split(",")
        key = (f[i_d2], f[i_t3])
        if key not in poses:
            poses.append(key)
        k = poses.index(key)
        f[i_d2], f[i_t3] = repr(0.6 + 0.05 * k), repr(-1.9 + 0.05 * k)
        line.append(",".join(f))
    refused(write(os.path.join(tmp, "line.csv"), "\n".join(line) + "\n"), "do not constrain")
    # The reference poses' kinematics and LED heights are read from the
    # sweep's own rows (their x0,y0,z0 are the forward kinematics of their
    # joints): options that contradict them are refused, naming both.
    out_model = os.path.join(tmp, "refused.yaml")
    rc, _, err = run("solve", "--samples", calib, "--method", "refined", "--reference", ref, "--a3", "0.9",
                     "--out", out_model)
    check(rc == 2 and "--a3 0.9 m disagrees with " + calib in err and "a3 = 1 m" in err,
          "a contradicting --a3 is refused with the sweep's own value: " + err.strip())
    rc, _, err = run("solve", "--samples", calib, "--method", "refined", "--reference", ref, "--led-heights",
                     "0.085", "0.185", "0.285", "--out", out_model)
    check(rc == 2 and "--led-heights does not list 0.385 m" in err,
          "--led-heights without one of the sweep's LEDs is refused: " + err.strip())
    check(not os.path.exists(out_model), "no model written for a refused option")
    rc, out, err = run("solve", "--samples", calib, "--method", "refined", "--reference", ref, "--a3", "1.0",
                       "--led-heights", "0.085", "0.185", "0.285", "0.385", "--out", os.path.join(tmp, "agree.yaml"))
    check(rc == 0, "options that agree with the sweep are accepted (%s)" % err.strip())
    # A typo of 2 cm across the line of sight, where the images are good to
    # about a millimetre: refused (line 12).
    typo = list(rows)
    f = typo[11].split(",")
    f[i_x0] = repr(float(f[i_x0]) + 0.02)
    typo[11] = ",".join(f)
    refused(write(os.path.join(tmp, "typo2.csv"), "\n".join(typo) + "\n"), "line 12", "disagrees with the images")
    # A typo in one surveyed coordinate: 9 cm off in x0 on line 7.
    typo = list(rows)
    f = typo[6].split(",")
    f[i_x0] = repr(float(f[i_x0]) + 0.09)
    typo[6] = ",".join(f)
    refused(write(os.path.join(tmp, "typo.csv"), "\n".join(typo) + "\n"), "line 7", "disagrees with the images")


def case_study(tmp):
    # Every candidate against the truth for one shape, and the same shape
    # mirrored (docs/accuracy/arm_error.md, "What the sweep cannot decide").
    out_json = os.path.join(tmp, "reach.json")
    rc, out, err = run("study", "--scenario", SCENARIO, "--shape", "reach", "--validation-samples", "300",
                       "--json", out_json)
    check(rc == 0, "study exits 0 (%s)" % err.strip())
    reach = json.load(open(out_json))
    check(len(reach) == 1 and reach[0]["shape"] == "reach" and reach[0]["mirrored"] is False,
          "study --shape reach: one case, not mirrored")
    check(reach[0]["chosen"] == "refined" and reach[0]["worst_over_best"] <= 1.03,
          "the reach chooses the refined model within 1.03 of the best (%s, %.3f)"
          % (reach[0]["chosen"], reach[0]["worst_over_best"]))
    mirrored_json = os.path.join(tmp, "mirrored.json")
    rc, out, err = run("study", "--scenario", SCENARIO, "--shape", "reach", "--validation-samples", "300",
                       "--json", mirrored_json, "--mirror")
    check(rc == 0 and "**Mirrored**" in out, "study --mirror exits 0 and says so in its table")
    m = json.load(open(mirrored_json))[0]
    arm = [c for c in m["candidates"] if c["kind"] == "refined_arm"][0]
    # The mirrored reach (zero error retracted, the arm highest extended) gives
    # a term of the sag's sign that passes every test of the sweep; its zero at
    # full extension puts the arm's error there into the cameras' height.
    check(m["mirrored"] is True and arm["arm_per_m_mm"] > 0 and m["chosen"] == "refined_arm",
          "mirrored: a positive term, kept (%s, %.2f mm/m)" % (m["chosen"], arm["arm_per_m_mm"]))
    check(m["worst_over_best"] > 1.3, "mirrored: the kept term is far from the best candidate (%.3f), which only a "
          "survey can show" % m["worst_over_best"])


def main():
    tmp = tempfile.mkdtemp(prefix="tdh_calib_cli_")
    try:
        globals()["case_" + CASE](tmp)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


main()
