"""Plots the CSV files of `adpilot follow --scenario NAME --csv FILE` (report Figs. 24-29).

  adpilot follow --scenario circle --csv circle.csv && tools/plot_follow.py circle.csv
  tools/plot_follow.py platoon.csv --out platoon.png

The layout is chosen from the columns: circle/mixed (trajectories and errors of the learned
and the initial controller), platoon (the norms of (80) per vehicle and Q), oscillating
(errors and u_e for Q = 0.5 I6 and 10 I6), friction (errors with and without re-learning).
Needs matplotlib; without --out it opens a window.
"""
import argparse
import csv
import sys


def read(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    header, data = rows[0], [[float(v) for v in r] for r in rows[1:]]
    return {name: [r[i] for r in data] for i, name in enumerate(header)}


def errors(ax, d, prefix, label):
    names = ["z1", "z2", "e3", "e4", "e5", "e6"]
    for n in names:
        key = prefix + n + "1"
        if key in d:
            ax.plot(d["t"], d[key], label=n)
    ax.set_title(label)
    ax.set_xlabel("t [s]")
    ax.grid(True)
    ax.legend(fontsize="small", ncol=3)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("csv")
    ap.add_argument("--out", help="write the figure to this file instead of showing it")
    a = ap.parse_args()
    try:
        import matplotlib
        if a.out:
            matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        sys.exit("plot_follow.py needs matplotlib: run tools/install-deps tools/deps/extra/demo.txt")
    d = read(a.csv)
    if "vehicle" in d:  # platoon table: Q, vehicle, z_norm_eq80, z_norm_l2
        fig, axes = plt.subplots(1, 2, figsize=(11, 4))
        for q in sorted(set(d["Q"])):
            idx = [i for i, v in enumerate(d["Q"]) if v == q]
            for ax, key in zip(axes, ["z_norm_eq80", "z_norm_l2"]):
                ax.plot([d["vehicle"][i] for i in idx], [d[key][i] for i in idx], "o-",
                        label=f"Q = {q:g} I6")
        for ax, title in zip(axes, ["eq. (80): ∫|z| dt", "ℓ2: (∫|z|² dt)^½"]):
            ax.set_xlabel("vehicle l")
            ax.set_title(title)
            ax.grid(True)
            ax.legend()
    elif "mu_scale" in d:  # friction
        fig, axes = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
        for n in ["z1", "z2", "e3", "e4", "e5", "e6"]:
            axes[0].plot(d["t"], d[n], label=n)
        axes[0].set_title("re-learning car")
        axes[1].plot(d["t"], d["fixed_z1"], label="z1")
        axes[1].plot(d["t"], d["fixed_z2"], label="z2")
        axes[1].set_title("fixed controller")
        for ax in axes:
            ax.grid(True)
            ax.legend(fontsize="small", ncol=6)
        axes[1].set_xlabel("t [s]")
    elif "q10_z11" in d:  # oscillating
        fig, axes = plt.subplots(2, 2, figsize=(12, 7), sharex=True)
        errors(axes[0][0], d, "", "errors, Q = 0.5 I6")
        errors(axes[0][1], d, "q10_", "errors, Q = 10 I6")
        for ax, p, q in [(axes[1][0], "", "0.5"), (axes[1][1], "q10_", "10")]:
            ax.plot(d["t"], d[p + "ue11"], label="u_e1 [m/s²]")
            ax.plot(d["t"], d[p + "ue21"], label="u_e2 [rad]")
            ax.set_title(f"feedback input, Q = {q} I6")
            ax.grid(True)
            ax.legend()
    else:  # circle / mixed: learned run with the initial controller's columns prefixed init_
        fig, axes = plt.subplots(1, 3, figsize=(15, 4.5))
        axes[0].plot(d["xL"], d["yL"], "k-", label="leader")
        axes[0].plot(d["x1"], d["y1"], label="follower, learned")
        if "init_x1" in d:
            axes[0].plot(d["init_x1"], d["init_y1"], "--", label="follower, initial")
        axes[0].set_aspect("equal")
        axes[0].legend()
        axes[0].grid(True)
        errors(axes[1], d, "", "errors, learned controller")
        errors(axes[2], d, "init_", "errors, initial controller")
    fig.tight_layout()
    if a.out:
        fig.savefig(a.out, dpi=120)
    else:
        plt.show()


if __name__ == "__main__":
    main()
