"""Plots `adpilot sim lane-change --csv FILE` like the report's Fig. 9: the four lateral error
states during training (u = -K0 x + eta) and during the two test runs (K0 and the learned K).

    tools/plot_lane_change.py lane_change.csv -o lane_change.png
"""
import argparse
import csv
import sys


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("csv")
    ap.add_argument("-o", "--output", default="lane_change.png")
    ap.add_argument("--ts", type=float, default=0.083, help="sample time in s (default 0.083)")
    a = ap.parse_args()
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = {}
    with open(a.csv) as f:
        for row in csv.DictReader(f):
            runs.setdefault(row["phase"], []).append(row)
    labels = ["$x_1$ lateral error (m)", "$x_2$ (m/s)", "$x_3$ heading error (rad)", "$x_4$ (rad/s)"]
    style = {"training": ("tab:red", "training, $-K_0x+\\eta$"),
             "test_k0": ("tab:gray", "test, $K_0$"),
             "test_learned": ("tab:blue", "test, learned $K$")}
    fig, axes = plt.subplots(4, 1, figsize=(7, 8), sharex=True)
    for phase, rows in runs.items():
        color, label = style.get(phase, (None, phase))
        t = [int(r["k"]) * a.ts for r in rows]
        for i, ax in enumerate(axes):
            ax.plot(t, [float(r[f"x{i + 1}"]) for r in rows], color=color, label=label)
    for ax, label in zip(axes, labels):
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="upper right")
    axes[-1].set_xlabel("time (s)")
    fig.suptitle("Lane change: training and testing (cf. report Fig. 9)")
    fig.tight_layout()
    fig.savefig(a.output, dpi=120)
    print(a.output)


if __name__ == "__main__":
    sys.exit(main())
