#!/usr/bin/env python3
"""Where a run's searches went, from its MCAP logs: per trial, the nearest the commanded
target and the measured peg tip came to the true hole axis during the search, and the
lowest the tip got (height above the true mouth) within 2 mm of the axis.

    .venv/bin/python scripts/search_reach.py RUN_DIR

A miss whose commanded spiral passed over the axis but whose tip did not was held off the
hole by contact; a tip that rode above the mouth near the hole was tilted on its rim."""

import glob
import json
import math
import sys

import numpy as np
from mcap.reader import make_reader


def rotation(q):
    x, y, z, w = q["x"], q["y"], q["z"], q["w"]
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def in_hole_mm(hole, point):
    """A base-frame point (m) in the true hole frame, mm."""
    origin, rot = hole
    return rot.T @ (point - origin) * 1e3


def trial_reach(path, search_end_s):
    hole, tip_min, target_min, low_near = None, math.inf, math.inf, math.inf
    with open(path, "rb") as f:
        for _, channel, message in make_reader(f).iter_messages():
            t = message.log_time / 1e9
            if t > search_end_s:
                break
            m = json.loads(message.data)
            if channel.topic == "/tf" and m["child_frame_id"] == "hole" and hole is None:
                tr = m["translation"]
                hole = (np.array([tr["x"], tr["y"], tr["z"]]), rotation(m["rotation"]))
            elif hole is None:
                continue
            elif channel.topic == "/tf" and m["child_frame_id"] == "peg":
                tr = m["translation"]
                rel = in_hole_mm(hole, np.array([tr["x"], tr["y"], tr["z"]]))
                d = math.hypot(rel[0], rel[1])
                if rel[2] < 1.0:
                    tip_min = min(tip_min, d)
                if d < 2.0 and t > 1.0:
                    low_near = min(low_near, rel[2])
            elif channel.topic == "/command" and isinstance(m.get("target"), dict):
                p = m["target"]["position"]
                rel = in_hole_mm(hole, np.array([p["x"], p["y"], p["z"]]))
                target_min = min(target_min, math.hypot(rel[0], rel[1]))
    return tip_min, target_min, low_near


def main(run_dir):
    records = [json.loads(line) for line in open(f"{run_dir}/results.jsonl")]
    print("trial policy   reached  target_min_mm  tip_min_mm  lowest_near_axis_mm")
    for r in records:
        path = f"{run_dir}/mcap/trial{r['trial']:04d}-{r['policy']}.mcap"
        if not glob.glob(path):
            continue
        tip, target, low = trial_reach(path, r["search_time_s"] or math.inf)
        print(f"{r['trial']:5d} {r['policy']:8s} {str(r['partial_insertion']):7s}"
              f"  {target:13.2f}  {tip:10.2f}  {low:19.2f}")


if __name__ == "__main__":
    main(sys.argv[1])
