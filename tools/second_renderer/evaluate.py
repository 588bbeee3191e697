"""Scores `seadock estimate` on the pairs `render.py` wrote: per pair the
detection, Eq. (1) and the worst ball's centre error (left optical frame,
mm), then the detections' median and 90th percentile; on pairs rendered
without the marker (`marker=absent`) every detection is a false one.

    python3 evaluate.py OUT_DIR [seadock estimate flags...]

The rig and marker files `render.py` wrote beside the pairs (`rig.yml`,
`marker.toml`) are passed as `--calib` and `--marker`. The binary is
`SEADOCK` from the environment, else `seadock` on the PATH.
"""
import json
import os
import subprocess
import sys

import numpy as np

root, flags = sys.argv[1], sys.argv[2:]
seadock = os.environ.get("SEADOCK", "seadock")
for name, flag in (("rig.yml", "--calib"), ("marker.toml", "--marker")):
    if os.path.exists(f"{root}/{name}"):
        flags = [flag, f"{root}/{name}", *flags]
with open(f"{root}/truth.json") as f:
    truth = json.load(f)
found, false = [], 0
for t in truth:
    k = t["k"]
    run = subprocess.run([seadock, "estimate", f"{root}/{k}_left.jpg", f"{root}/{k}_right.jpg", *flags],
                         capture_output=True, text=True)
    if run.returncode != 0:
        print(k, "error:", run.stderr.strip())
        continue
    e = json.loads(run.stdout)
    if t["balls_left_optical_mm"] is None:
        false += e["detected"]
        print(k, "FALSE DETECTION" if e["detected"] else "nothing", "F %.3f" % e["fitness"])
        continue
    error = max(np.linalg.norm(np.array(b["center_mm"]) - np.array(c))
                for b, c in zip(e["balls"], t["balls_left_optical_mm"]))
    if e["detected"]:
        found.append(error)
    print(k, "detected" if e["detected"] else "missed", "F %.3f" % e["fitness"],
          "error %.2f mm" % error, "at %.0f mm" % t["position_mm"][0])
if truth and truth[0]["balls_left_optical_mm"] is None:
    print("%s: %d false detections of %d pairs without the marker" % (root, false, len(truth)))
    sys.exit(0)
summary = "%s: %d/%d detected" % (root, len(found), len(truth))
if found:
    summary += ", worst-ball error median %.2f mm, p90 %.2f mm" % (
        np.median(found), np.quantile(found, 0.9))
print(summary)
