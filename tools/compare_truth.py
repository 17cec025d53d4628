#!/usr/bin/env python3
"""Scores an `octcal calibrate` result against a simulated run's hidden ground truth.

Usage: compare_truth.py CALIBRATION.json TRUTH.json
Prints the rotation error (degrees) and the position error of the estimated transform over the
calibration's field (a 1 mm cube around the true tips), in µm. Only for simulated data: the
estimators never read the truth file; this script only scores their result.
"""
import json
import math
import sys


def matmul(a, b):
    return [[sum(a[i][k] * b[k][j] for k in range(len(b))) for j in range(len(b[0]))] for i in range(len(a))]


def apply(m, p):
    return [sum(m[i][k] * p[k] for k in range(3)) + m[i][3] for i in range(3)]


def main():
    if len(sys.argv) != 3:
        sys.exit("usage: compare_truth.py CALIBRATION.json TRUTH.json")
    cal = json.load(open(sys.argv[1]))
    truth = json.load(open(sys.argv[2]))
    m_est = cal["matrix"]
    m_true = truth["X_RO"]["matrix"]
    r_est = [row[:3] for row in cal["rotation"]]
    r_true = [row[:3] for row in m_true[:3]]
    r_rel = matmul(r_est, [list(col) for col in zip(*r_true)])
    angle = math.degrees(math.acos(max(-1.0, min(1.0, (r_rel[0][0] + r_rel[1][1] + r_rel[2][2] - 1.0) / 2.0))))
    # With pure translations the robot reports a reference point that sits tool_offset_mm from
    # the tip; a correct calibration maps the OCT tip onto that reported point.
    offset = [0.0, 0.0, 0.0] if truth.get("full_poses") else truth["tool_offset_mm"]
    tips = [f["p_Tip_O_mm"] for f in truth["frames"]]
    centre = [sum(p[a] for p in tips) / len(tips) for a in range(3)]
    errors = []
    for dx in (-0.5, 0.0, 0.5):
        for dy in (-0.5, 0.0, 0.5):
            for dz in (-0.5, 0.0, 0.5):
                p = [centre[0] + dx, centre[1] + dy, centre[2] + dz]
                e = apply(m_est, p)
                t = [x - o for x, o in zip(apply(m_true, p), offset)]
                errors.append(1000.0 * math.dist(e, t))
    # What remains includes the detector's constant offset between the visible and the true
    # tip (a few µm), which a real system cannot see either.
    print(f"rotation error vs truth: {angle:.3f} deg (predicted 90 % bound {cal.get('rotation_bound90_deg', float('nan')):.3f} deg)")
    print(f"transform error over a 1 mm cube around the tips: mean {sum(errors) / len(errors):.1f} µm, "
          f"spread {max(errors) - min(errors):.1f} µm")


if __name__ == "__main__":
    main()
