"""The image log of a running loop (tdh-vision run with the true model +
tdh-simplc tripout on 127.0.0.1): it fills with the frames worth a look
(here every found pipe counts as low confidence, so there are many), stays
under its quota, lists and serves its entries on the web page,
`tdh-vision locate` reproduces a logged result from the entry alone, the
frames around a fault are kept, and the ring survives a restart."""
import json
import os
import shutil
import subprocess
import time

from service_common import TDH_VISION, check, fail, start_service, stop, wait_port
from web_common import Loop, get, get_json, wait_until

PORT, WEB = 15480, 15481
TOKEN = "rig-floor-9"
QUOTA_MB = 3.0


def disk_bytes(d):
    """The finished entries (an entry being written is under .tmp-, not yet in the ring)."""
    return sum(os.path.getsize(os.path.join(r, f)) for r, _, fs in os.walk(d) for f in fs
               if "/.tmp-" not in r)


def main():
    loop = None
    try:
        loop = Loop(PORT, WEB, token=TOKEN, web={"image_log": {
            "enabled": True, "quota_mb": QUOTA_MB, "low_confidence": 1.0, "min_interval_s": 0.2,
            "fault_frames_after": 2}})
        images = os.path.join(loop.work, "images")

        lg = wait_until(lambda: (lambda j: j if any(e["reason"] == "low_confidence" for e in j["entries"])
                                 and j["deleted"] > 0 else None)(get_json(WEB, "/api/imagelog")), 60, 0.5)
        check(lg is not None, "the image log fills with low-confidence frames until the quota deletes the oldest")
        check(disk_bytes(images) <= QUOTA_MB * 1024 * 1024,
              f"on disk {disk_bytes(images) / 1048576:.2f} MB within the {QUOTA_MB:.0f} MB quota "
              f"({lg['written']} written, {lg['deleted']} deleted)")
        # The ring turns over in seconds here: the entry is copied at once and
        # checked in the copy (the quota may delete it meanwhile).
        entry = next(e for e in lg["entries"] if e["reason"] == "low_confidence")
        path = os.path.join(loop.work, "entry")
        shutil.copytree(os.path.join(images, entry["name"]), path)
        check(sorted(os.listdir(path)) == ["left.png", "model.yaml", "result.json", "right.png"],
              f"an entry is the PNG pair, the result and the model ({entry['name']})")
        # Downloads: the newest entry, compared with its files on disk at once.
        entry = get_json(WEB, "/api/imagelog")["entries"][0]

        # Listed and downloadable from the page; the PNGs behind the token.
        q = f"/api/imagelog/file?entry={entry['name']}&file=left.png"
        check(get(WEB, q)[0] == 401, "an entry's PNG without the token: 401")
        status, headers, body = get(WEB, q + f"&token={TOKEN}")
        on_disk = open(os.path.join(images, entry["name"], "left.png"), "rb").read()
        check(status == 200 and headers["content-type"] == "image/png" and body == on_disk,
              "the PNG downloads byte for byte")
        status, _, body = get(WEB, f"/api/imagelog/file?entry={entry['name']}&file=result.json")
        check(status == 200 and json.loads(body)["reason"] == entry["reason"], "result.json downloads")
        result = json.load(open(os.path.join(path, "result.json")))
        check(status == 200 and result["pipe_found"] and result["joints"] is not None,
              "result.json: the loop's result with the joints at the capture")
        check(get(WEB, f"/api/imagelog/file?entry={entry['name']}&file=../../vision.yaml")[0] == 404,
              "nothing but the log's own files")

        # `tdh-vision locate` reproduces it offline from the entry alone, for
        # the job's pipe size the loop looked for.
        check(abs(result.get("pipe_diameter_m", 0) - 0.073) < 1e-9 and
              "--pipe-diameter 0.073" in result["reproduce"],
              f"result.json names the job's pipe size, and the command passes it ({result['reproduce']})")
        args = result["reproduce"].split()[2:]
        r = subprocess.run([TDH_VISION, "locate", *args], cwd=path, capture_output=True, text=True, timeout=30)
        check(r.returncode == 0, f"tdh-vision locate on the entry (exit {r.returncode} {r.stderr.strip()})")
        offline = json.loads(r.stdout)
        diff = max(abs(a - b) for a, b in zip(offline["grab_point_m"], result["grab_point_m"]))
        check(offline["pipe_found"] and diff < 1e-9 and abs(offline["confidence"] - result["confidence"]) < 1e-9,
              f"locate gives the logged grab point again (difference {diff:.1e} m)")

        # A fault: the PLC stops (link lost, no more frames): the frame before it is kept.
        stop(loop.plc)
        loop.plc = None
        lg = wait_until(lambda: (lambda j: j if any(e["reason"].startswith("fault_") for e in j["entries"])
                                 else None)(get_json(WEB, "/api/imagelog")), 20, 0.5)
        check(lg is not None, "the frames around the fault are kept: " +
              ", ".join(sorted({e["reason"] for e in (lg or get_json(WEB, "/api/imagelog"))["entries"]})))

        # A restart: the ring is still there, and listed.
        before = [e["name"] for e in get_json(WEB, "/api/imagelog")["entries"]]
        stop(loop.service)
        on_disk = sorted(n for n in os.listdir(images) if not n.startswith("."))
        loop.service = start_service(loop.config, loop.service_log + ".2")
        if not wait_port(WEB):
            fail("the web page does not come back after the restart")
        after = [e["name"] for e in get_json(WEB, "/api/imagelog")["entries"]]
        # (the restarted loop may add entries of its own: every one on disk before it must still be listed)
        check(len(on_disk) > 0 and set(on_disk) <= set(after),
              f"after a restart the image log lists the {len(on_disk)} entries that were on disk ({len(after)} now)")
    finally:
        if loop:
            loop.close()


if __name__ == "__main__":
    main()
