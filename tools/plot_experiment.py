#!/usr/bin/python3
"""Draws the figures of `octcal experiment` from its experiment.json (Debian's python3-matplotlib).

Usage: plot_experiment.py OUT_DIR
Writes OUT_DIR/fig10_boxplots.png (e_i per trajectory, target and method, as the paper's
Fig. 10), OUT_DIR/fig8_9_trajectories.png (robot positions against the transformed OCT points,
Figs. 8-9) and OUT_DIR/fig11_noise.png (mean e_i against the added noise, Fig. 11).
"""
import json
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

METHODS = ["svdt", "qt", "qkt", "robust"]


def main():
    if len(sys.argv) != 2:
        sys.exit("usage: plot_experiment.py OUT_DIR")
    out = sys.argv[1]
    with open(os.path.join(out, "experiment.json")) as f:
        e = json.load(f)
    trajectories = e["trajectories"]

    fig, axes = plt.subplots(1, 4, figsize=(16, 4), sharey=True)
    for ax, (traj, target) in zip(axes, [(t, g) for t in ("1", "2") for g in ("needle", "ball")]):
        runs = trajectories[traj][target]["methods"]
        data = [[1000 * r for r in runs[m].get("residuals_mm", [])] for m in METHODS]
        ax.boxplot(data, labels=[m.upper() for m in METHODS])
        ax.set_title(f"trajectory #{traj}, {target}")
        ax.grid(axis="y", alpha=0.3)
    axes[0].set_ylabel("e_i (µm)")
    fig.suptitle("per-point error e_i = |p_robot − (R p_oct + T)| (paper Fig. 10: mean 9.2 µm needle, 7.0 µm ball)")
    fig.tight_layout()
    fig.savefig(os.path.join(out, "fig10_boxplots.png"), dpi=110)

    fig = plt.figure(figsize=(12, 5))
    for n, traj in enumerate(("1", "2")):
        ax = fig.add_subplot(1, 2, n + 1, projection="3d")
        t = trajectories[traj]["needle"]
        robot = t["robot_mm"]
        ax.plot([p[0] for p in robot], [p[1] for p in robot], [p[2] for p in robot], "o-", ms=3, label="robot")
        if "oct_in_robot_mm" in t:
            oct_points = t["oct_in_robot_mm"]
            ax.plot([p[0] for p in oct_points], [p[1] for p in oct_points], [p[2] for p in oct_points], "x",
                    label="OCT tip, transformed (QKT)")
        ax.set_title(f"trajectory #{traj} (robot frame, mm)")
        ax.legend()
    fig.tight_layout()
    fig.savefig(os.path.join(out, "fig8_9_trajectories.png"), dpi=110)

    fig, ax = plt.subplots(figsize=(7, 4))
    noise = e["noise"]
    for target in ("needle", "ball"):
        rows = [r for r in noise if r.get(f"{target}_mean_um") is not None]
        ax.plot([r["sigma"] for r in rows], [r[f"{target}_mean_um"] for r in rows], "o-", label=target)
    ax.set_xlabel("added Gaussian noise σ (grey levels)")
    ax.set_ylabel("mean e_i (µm), QKT, trajectory #1")
    ax.set_title("noise test (paper Fig. 11: needle stable to σ = 24, ball to 36)")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(os.path.join(out, "fig11_noise.png"), dpi=110)
    print(f"figures written to {out}")


if __name__ == "__main__":
    main()
