"""The surveyed reference step over the registers, as real processes on
127.0.0.1: tdh-vision run starts uncalibrated with the survey of the default
world's eight reference poses in its configuration
(calibration.reference.survey_file: the reference.csv that `tdh-calib synth`
writes, x0,y0,z0 as a total station measured them), tdh-simplc --program
calibrate runs the in-situ calibration (the box proposes the refined model
with the in-situ sag term, the PLC accepts it), then tdh-simplc --program
reference holds the LED tool at each taught pose (holding reference_pose),
the box records each (reference_pose_recorded), fits the arm-error
polynomial to the survey, re-solves the sweep with it, and the PLC accepts
the new proposal. The registers name the active camera and arm models
before and after; the model file records the choice, its reason and the
polynomial; the installed model is checked on the validation areas against
true positions (the issue's target with 8 poses: within 1.10 x the true rig).

  reference_test.py [PORT]          the step accepted
  reference_test.py --typo [PORT]   first a survey file with a malformed row stops the start naming the file
                                    and the line; then a surveyed coordinate mistyped by 4 cm: the step fails
                                    with fault 13 REFERENCE_REFUSED, the journal names the survey file's line,
                                    and the model accepted before stays active (arm model IN_SITU_SAG)
"""
import csv
import os
import subprocess
import sys
import tempfile
import time

import yaml

from service_common import ROOT, TDH_VISION, check, fail, read, start_service, status_bits, stop, wait_port, write_config
import closed_loop
from closed_loop import TDH_CALIB, simplc, tail, validate_against_truth

SCENARIO = os.path.join(ROOT, "config", "scenarios", "default.yaml")
CAMERA_MODEL = {0: "NONE", 1: "DLT", 2: "SDLT", 3: "REFINED"}
ARM_MODEL = {0: "NONE", 1: "IN_SITU_SAG", 2: "SURVEYED"}


def model_registers(port):
    r = read(port, "camera_model", "arm_model", "arm_model_uncertainty", "reference_pose_recorded", "reference_accuracy",
             "fault_code", "accuracy_mae")
    return {k: (v.get("value") if v.get("valid", True) else None) for k, v in r.items()}


def write_survey(src, dst, typo_row=None):
    """A copy of the survey; typo_row: that data row's z0 4 cm off (a digit mistyped)."""
    with open(src) as f:
        rows = list(csv.reader(f))
    header = rows[0]
    if typo_row is not None:
        z = header.index("z0")
        rows[typo_row][z] = repr(float(rows[typo_row][z]) + 0.04)
    with open(dst, "w", newline="") as f:
        csv.writer(f).writerows(rows)
    return typo_row + 1 if typo_row is not None else None  # its line in the file (the header is line 1)


def main():
    args = [a for a in sys.argv[1:]]
    typo = "--typo" in args
    args = [a for a in args if a != "--typo"]
    port = int(args[0]) if args else (15493 if typo else 15492)
    out = tempfile.mkdtemp(prefix="tdh-reference-")
    data = os.path.join(out, "synth")
    subprocess.run([TDH_CALIB, "synth", "--scenario", SCENARIO, "--out", data], check=True, stdout=subprocess.DEVNULL)
    survey = os.path.join(out, "survey.csv")
    typo_line = write_survey(os.path.join(data, "reference.csv"), survey, typo_row=9 if typo else None)
    shm = f"/tdh_reference_{port}_{os.getpid()}"
    camera = {"source": "shm", "shm": {"name": shm, "lost_after_s": 1.0}}

    if typo:
        # A malformed survey file stops the start, naming the file and the line.
        bad = os.path.join(out, "bad_survey.csv")
        with open(survey) as f:
            lines = f.readlines()
        cols = lines[0].strip().split(",")
        fields = lines[3].rstrip("\n").split(",")
        fields[cols.index("d2")] = ""
        lines[3] = ",".join(fields) + "\n"
        with open(bad, "w") as f:
            f.writelines(lines)
        bad_dir = os.path.join(out, "bad")
        os.makedirs(bad_dir)
        cfg = write_config(bad_dir, port, camera=camera, calibration={"reference": {"survey_file": bad}})
        p = subprocess.run([TDH_VISION, "run", "--config", cfg], capture_output=True, text=True, timeout=20)
        msg = p.stdout + p.stderr
        check(p.returncode != 0 and "bad_survey.csv" in msg and "line 4" in msg,
              f"a survey row without d2 stops the start naming the file and the line (exit {p.returncode}: "
              f"{msg.strip().splitlines()[-1] if msg.strip() else ''})")

    cfg = write_config(out, port, logging={"level": "info", "repeat_interval_s": 10.0}, camera=camera,
                       calibration={"reference": {"survey_file": survey}})
    vision_log = os.path.join(out, "vision.log")
    proc = start_service(cfg, vision_log)
    try:
        if not wait_port(port, 15.0):
            fail(f"tdh-vision run does not serve on {port}")
        r = model_registers(port)
        check(r["camera_model"] == 0 and r["arm_model"] == 0 and r["arm_model_uncertainty"] is None,
              f"uncalibrated: camera_model NONE, arm_model NONE, no uncertainty ({r})")
        t = time.time()
        rc = simplc(["--scenario", SCENARIO, "--program", "calibrate"], port, shm, os.path.join(out, "calibrate.log"),
                    timeout=90)
        if rc != 0:
            print(tail(os.path.join(out, "calibrate.log")))
            print(tail(vision_log))
        check(rc == 0, f"in-situ calibration accepted (tdh-simplc exit {rc}, {time.time() - t:.1f} s)")
        r = model_registers(port)
        with open(os.path.join(out, "model.yaml")) as f:
            m = yaml.safe_load(f)
        check(m["choice"]["candidate"] == "refined_arm" and "held-out error" in m["choice"]["reason"],
              f"the model file records the choice and its reason: {m['choice']['candidate']}: {m['choice']['reason']}")
        check(CAMERA_MODEL.get(r["camera_model"]) == "REFINED" and ARM_MODEL.get(r["arm_model"]) == "IN_SITU_SAG" and
              r["arm_model_uncertainty"] is not None and 0 < r["arm_model_uncertainty"] < 0.003,
              f"in situ: camera_model REFINED, arm_model IN_SITU_SAG, uncertainty "
              f"{(r['arm_model_uncertainty'] or 0) * 1e3:.2f} mm (model file "
              f"{m['choice'].get('arm_uncertainty_m', float('nan')) * 1e3:.2f} mm)")
        with open(vision_log) as f:
            check(any("calibration: proposes refined_arm" in l for l in f), "the journal names the proposal and why")
        in_situ = validate_against_truth(os.path.join(out, "model.yaml"), SCENARIO, os.path.join(out, "in_situ"))

        t = time.time()
        rc = simplc(["--scenario", SCENARIO, "--program", "reference"], port, shm, os.path.join(out, "reference.log"),
                    timeout=90)
        ref_s = time.time() - t
        r = model_registers(port)
        with open(vision_log) as f:
            journal = f.read()
        if typo:
            check(rc == 3, f"the reference step fails at the PLC (tdh-simplc exit {rc})")
            # What the PLC saw when the box failed the command (after the soft PLC
            # exits its cameras are gone, and CAMERAS_LOST outranks it).
            with open(os.path.join(out, "reference.log")) as f:
                plc_lines = [l.strip() for l in f if "CALIB_REFERENCE failed by the box" in l]
            check(plc_lines and "fault_code 13" in plc_lines[0],
                  f"the PLC sees the command failed with fault_code 13 REFERENCE_REFUSED: "
                  f"{plc_lines[0] if plc_lines else 'no such line'}")
            lines = [l.strip() for l in journal.splitlines() if "reference refused" in l]
            check(lines and f"line {typo_line}" in lines[-1],
                  f"the journal names the survey file's line {typo_line}: {lines[-1] if lines else 'nothing'}")
            check(ARM_MODEL.get(r["arm_model"]) == "IN_SITU_SAG" and r["reference_accuracy"] is None,
                  "the model accepted before stays active (arm_model IN_SITU_SAG)")
            with open(os.path.join(out, "model.yaml")) as f:
                check("arm_polynomial" not in yaml.safe_load(f), "the model file is unchanged")
            check(status_bits(port)["calibrated"], "still calibrated")
            print(f"logs in {out}")
            return
        if rc != 0:
            print(tail(os.path.join(out, "reference.log")))
            print(tail(vision_log))
        check(rc == 0, f"the reference step accepted over the registers (tdh-simplc exit {rc}, {ref_s:.1f} s)")
        check(r["reference_pose_recorded"] == 8, f"all 8 taught poses recorded (last {r['reference_pose_recorded']})")
        with open(os.path.join(out, "model.yaml")) as f:
            m = yaml.safe_load(f)
        ap = m.get("arm_polynomial")
        check(ap is not None and ap["poses"] == 8 and m["choice"]["candidate"].endswith("+reference"),
              f"the model file records the surveyed polynomial (order {ap and ap['order']}, {ap and ap['poses']} "
              f"poses) and the choice {m['choice']['candidate']}")
        check(CAMERA_MODEL.get(r["camera_model"]) == "REFINED" and ARM_MODEL.get(r["arm_model"]) == "SURVEYED" and
              r["arm_model_uncertainty"] is not None,
              f"camera_model REFINED, arm_model SURVEYED, uncertainty {(r['arm_model_uncertainty'] or 0) * 1e3:.2f} mm")
        check(r["reference_accuracy"] is not None and r["reference_accuracy"] < 0.004,
              f"reference_accuracy {(r['reference_accuracy'] or 0) * 1e3:.2f} mm at the surveyed points")
        surveyed = validate_against_truth(os.path.join(out, "model.yaml"), SCENARIO, os.path.join(out, "surveyed"))
        # The set-points now compensate the surveyed arm error: the loop still grabs.
        truth = os.path.join(out, "truth.csv")
        rc = simplc(["--scenario", SCENARIO, "--program", "tripout", "--pipes", "2", "--truth-log", truth], port, shm,
                    os.path.join(out, "tripout.log"), timeout=60)
        t = closed_loop.summarise_truth(truth)
        check(rc == 0 and t["racked"] >= 2,
              f"trip-out with the surveyed model: {t['racked']} of 2 pipes racked, grab-point error at the grab "
              f"{max(t['misses_m'] or [0]) * 1e3:.1f} mm at most (tdh-simplc exit {rc})")
    finally:
        stop(proc)
    print()
    print("| area | true rig mm | in situ mm (ratio) | surveyed mm (ratio) |")
    print("|---|---|---|---|")
    for area in sorted(surveyed):
        o = surveyed[area][1]["mae_ed_m"]
        a, b = in_situ[area][0]["mae_ed_m"], surveyed[area][0]["mae_ed_m"]
        print(f"| {area} | {o * 1e3:.2f} | {a * 1e3:.2f} ({a / o:.3f}) | {b * 1e3:.2f} ({b / o:.3f}) |")
    print(f"logs in {out}")
    # Measured 1.033-1.037 (with calibration.estimate_k2 false, as shipped).
    for area, (mm, o) in surveyed.items():
        check(mm["mae_ed_m"] <= 1.10 * o["mae_ed_m"],
              f"surveyed model on {area}: mean {mm['mae_ed_m'] * 1e3:.2f} mm within 1.10 x the true rig's "
              f"{o['mae_ed_m'] * 1e3:.2f} mm ({mm['mae_ed_m'] / o['mae_ed_m']:.3f})")


if __name__ == "__main__":
    main()
