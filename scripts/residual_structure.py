#!/usr/bin/env python3
"""Where a stereo calibration's corner residuals come from.

Reads the corner_residuals.csv that `mmcal calibrate-stereo` writes
(docs/formats.md) and splits each camera's inlier residual variance by
what the residuals share:
  - corner id: a component the same in every view of one printed corner
    (the print's local position error, a board bump);
  - image cell (an 8 x 6 grid of the image): a component tied to where in
    the image the corner falls (the lens model's misfit);
  - view: a component common to a whole view (a pose the board moved in).
For each grouping it prints the share of the variance that the group means
carry and, from it, the variance of a component common to the group: a
purely random residual gives the group means a share of about
groups / observations, and
    common variance ~= (share - g/n) / (1 - g/n) * total variance.
The groupings overlap (a corner id falls in similar cells when the views
are alike), so the components do not add up to the total.

usage: scripts/residual_structure.py corner_residuals.csv
"""
import collections
import csv
import math
import sys


def group_share(rows, key):
    groups = collections.defaultdict(list)
    for r in rows:
        groups[key(r)].append(r)
    total = sum(r["du"] ** 2 + r["dv"] ** 2 for r in rows) / (2 * len(rows))
    between = 0.0
    for members in groups.values():
        mu = sum(r["du"] for r in members) / len(members)
        mv = sum(r["dv"] for r in members) / len(members)
        between += (mu * mu + mv * mv) / 2 * len(members)
    share = between / len(rows) / total
    chance = len(groups) / len(rows)
    common = max(0.0, (share - chance) / (1 - chance)) * total if chance < 1 else 0.0
    return share, chance, common, len(groups)


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    path = sys.argv[1]
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        expected = ["view", "camera", "corner_id", "u_px", "v_px", "du_px",
                    "dv_px", "inlier"]
        if reader.fieldnames != expected:
            sys.exit(f"{path}: header {reader.fieldnames}, expected {expected}")
        rows = []
        for line, r in enumerate(reader, start=2):
            try:
                rows.append({"view": r["view"], "camera": r["camera"],
                             "id": int(r["corner_id"]),
                             "u": float(r["u_px"]), "v": float(r["v_px"]),
                             "du": float(r["du_px"]), "dv": float(r["dv_px"]),
                             "inlier": r["inlier"] == "1"})
            except (TypeError, ValueError) as e:
                sys.exit(f"{path}:{line}: {e}")
    for camera in ("left", "right"):
        inliers = [r for r in rows if r["camera"] == camera and r["inlier"]]
        if len(inliers) < 10:
            print(f"{camera}: {len(inliers)} inlier corners, too few")
            continue
        total = sum(r["du"] ** 2 + r["dv"] ** 2 for r in inliers) / (2 * len(inliers))
        width = max(r["u"] for r in inliers) + 1
        height = max(r["v"] for r in inliers) + 1
        print(f"{camera}: {len(inliers)} inlier corners, RMS per coordinate "
              f"{math.sqrt(total):.4f} px")
        for name, key in (
                ("corner id", lambda r: r["id"]),
                ("image cell", lambda r: (int(r["u"] / width * 8),
                                          int(r["v"] / height * 6))),
                ("view", lambda r: r["view"])):
            share, chance, common, groups = group_share(inliers, key)
            print(f"  {name:10s}: {groups:4d} groups, share {share:.3f} "
                  f"(random: {chance:.3f}), common component "
                  f"{math.sqrt(common):.4f} px per coordinate")


if __name__ == "__main__":
    main()
