#!/usr/bin/python3
"""Plots the CSVs that `tools/sil --out DIR` wrote, like the paper's Figures 5-14: for every
path and speed, one PNG with the paths, lateral error, steering angle, heading error and the
supervisor's drift flag of every controller that ran. Usage: plot_runs.py DIR"""
import csv
import glob
import math
import os
import re
import sys

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt


def load(f):
    with open(f) as fh:
        rows = list(csv.DictReader(fh))
    return {k: [float(r[k]) if k != "qp_status" else r[k] for r in rows] for k in rows[0]} if rows else None


def main(d):
    groups = {}
    for f in sorted(glob.glob(os.path.join(d, "*.csv"))):
        m = re.match(r"(.+)_(\d+)kmh_(mpc|lmpc|lmpc-paper)_(kinematic|dynamic)(.*)\.csv$", os.path.basename(f))
        if m:
            groups.setdefault((m.group(1), m.group(2), m.group(4), m.group(5)), []).append((m.group(3), f))
    written = 0
    for (path, kmh, plant, extra), runs in sorted(groups.items()):
        fig, ax = plt.subplots(5, 1, figsize=(9, 15))
        ref_drawn = False
        for ctrl, f in runs:
            r = load(f)
            if r is None:
                continue
            t = r["t_s"]
            if not ref_drawn:
                ax[0].plot(r["x_ref_m"], r["y_ref_m"], "k--", lw=1, label="reference (nearest point)")
                ref_drawn = True
            ax[0].plot(r["x_true_m"], r["y_true_m"], label=ctrl)
            ax[1].plot(t, r["e_lat_m"], label=ctrl)
            ax[2].plot(t, [math.degrees(v) for v in r["cmd_steer_rad"]], label=ctrl)
            ax[3].plot(t, [math.degrees(v) for v in r["e_heading_rad"]], label=ctrl)
            if ctrl != "mpc":
                ax[4].step(t, r["drift_flag"], where="post", label=ctrl + " flag")
            drift = r["drift_active"]
        ax[4].step(t, drift, "k:", where="post", label="drift injected")
        titles = ["path (true rear axle)", "lateral error [m]", "steering command [deg]",
                  "heading error [deg]", "supervisor drift flag"]
        for a, title in zip(ax, titles):
            a.set_title(title)
            a.grid(True)
            a.legend(fontsize=8)
        ax[0].set_xlabel("x [m]")
        ax[0].set_ylabel("y [m]")
        for a in ax[1:]:
            a.set_xlabel("t [s]")
        fig.suptitle(f"{path}, {kmh} km/h, {plant} plant{extra.replace('_', ' ')}")
        fig.tight_layout()
        out = os.path.join(d, f"{path}_{kmh}kmh_{plant}{extra}.png")
        fig.savefig(out, dpi=80)
        plt.close(fig)
        written += 1
    print(f"plot_runs: {written} PNG files in {d}", file=sys.stderr)


if __name__ == "__main__":
    main(sys.argv[1])
