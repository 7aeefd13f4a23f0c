"""Plots adpilot telemetry from the CSV files of tools/lcm/lcm2csv, in the style of the report's
figures (time in seconds on the x axis, one quantity per axis, units in the labels, grid).

    tools/lcm/plot CSVDIR [-o OUTDIR] [--only lateral,commands,gaps,adp] [--format png|pdf|svg]

Writes lateral.<fmt> (trajectory and the lateral error state x1..x4 of eqs. (1)-(2)),
commands.<fmt> (steering, speed, pulse widths), gaps.<fmt> (margins |gap_i| - S_i of ineq. (4),
decision) and adp.<fmt> (||dP|| per iteration, gain K, rank). A figure whose channel is absent
is skipped with a note."""

import argparse
import csv
import os
import sys

try:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
except ImportError:
    sys.exit("plot: matplotlib is missing: run tools/install-deps tools/deps/extra/demo.txt")

STYLE = {
    "font.family": "serif",
    "font.size": 9,
    "axes.grid": True,
    "grid.alpha": 0.4,
    "grid.linestyle": ":",
    "lines.linewidth": 1.3,
    "legend.fontsize": 8,
    "legend.framealpha": 0.9,
    "figure.dpi": 150,
    "savefig.bbox": "tight",
}


def read(csvdir, channel):
    path = os.path.join(csvdir, channel + ".csv")
    if not os.path.exists(path):
        return None
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    if len(rows) < 2:
        return None
    header, data = rows[0], rows[1:]
    cols = {}
    for i, name in enumerate(header):
        try:
            cols[name] = [float(r[i]) for r in data]
        except ValueError:
            cols[name] = [r[i] for r in data]
    # Time from the message's own utime (sample time), relative to its first message.
    base = cols["utime"][0] if "utime" in cols else cols["log_utime"][0]
    src = cols["utime"] if "utime" in cols else cols["log_utime"]
    cols["t"] = [(u - base) * 1e-6 for u in src]
    return cols


def lateral(d, out):
    fig = plt.figure(figsize=(7.0, 7.0))
    gs = fig.add_gridspec(3, 2, height_ratios=[1.0, 1.0, 1.0])
    ax = fig.add_subplot(gs[0, :])
    ax.plot(d["x_m"], d["y_m"], label="car")
    ax.plot(d["x_m"], d["lane_centre_y_m"], "--", label="tracked lane centre")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title("Trajectory")
    ax.legend(loc="best")
    names = [("$x_1$ lateral error (m)", "lateral_error_0"),
             ("$x_2 = \\dot x_1$ (m/s)", "lateral_error_1"),
             ("$x_3$ heading error (rad)", "lateral_error_2"),
             ("$x_4 = \\dot x_3$ (rad/s)", "lateral_error_3")]
    changes = [d["t"][i] for i in range(1, len(d["t"]))
               if d["target_lane"][i] != d["target_lane"][i - 1]]
    for k, (label, col) in enumerate(names):
        ax = fig.add_subplot(gs[1 + k // 2, k % 2])
        ax.plot(d["t"], d[col])
        for t in changes:
            ax.axvline(t, color="0.5", linewidth=0.8, linestyle="--")
        ax.set_xlabel("time (s)")
        ax.set_ylabel(label)
    fig.suptitle("Lateral error state (dashed: target lane changes)")
    fig.tight_layout()
    fig.savefig(out)
    plt.close(fig)


def commands(d, out):
    fig, axes = plt.subplots(3, 1, figsize=(7.0, 6.5), sharex=True)
    axes[0].plot(d["t"], d["steering_request_deg"], "--", label="requested")
    axes[0].plot(d["t"], d["steering_deg"], label="sent (limited)")
    axes[0].set_ylabel("steering (deg)")
    axes[0].legend(loc="best")
    axes[1].plot(d["t"], d["speed_request_mps"], "--", label="requested")
    axes[1].plot(d["t"], d["speed_mps"], label="sent")
    axes[1].set_ylabel("speed (m/s)")
    axes[1].legend(loc="best")
    axes[2].plot(d["t"], d["steering_pulse_us"], label="steering servo")
    axes[2].plot(d["t"], d["throttle_pulse_us"], label="ESC")
    axes[2].set_ylabel("pulse width (µs)")
    axes[2].set_xlabel("time (s)")
    axes[2].legend(loc="best")
    fig.suptitle("Actuator commands")
    fig.tight_layout()
    fig.savefig(out)
    plt.close(fig)


def gaps(d, out):
    fig, axes = plt.subplots(2, 1, figsize=(7.0, 5.5), sharex=True,
                             gridspec_kw={"height_ratios": [2.0, 1.0]})
    for i, name in enumerate(["LT", "FT", "LC", "FC"]):
        present = d[f"present_{i}"]
        margin = [m if p else float("nan") for m, p in zip(d[f"margin_m_{i}"], present)]
        axes[0].plot(d["t"], margin, label=name)
    axes[0].axhline(0.0, color="k", linewidth=0.8)
    axes[0].set_ylabel("margin $|g_i| - S_i$ (m)")
    axes[0].legend(loc="best", ncol=4)
    axes[0].set_title("Gap checker, ineq. (4): a negative margin fails the test")
    axes[1].step(d["t"], d["decision"], where="post", label="decision")
    axes[1].step(d["t"], d["abort_reason"], where="post", label="abort reason")
    axes[1].set_yticks([0, 1, 2, 3, 4])
    axes[1].set_yticklabels(["keep", "wait", "change", "abort", "done"])
    axes[1].set_xlabel("time (s)")
    axes[1].legend(loc="best")
    fig.tight_layout()
    fig.savefig(out)
    plt.close(fig)


def adp(d, out):
    fig, axes = plt.subplots(3, 1, figsize=(7.0, 7.0), sharex=True)
    t = [ti for ti, it in zip(d["t"], d["iteration"]) if it > 0]
    dp = [v for v, it in zip(d["delta_p"], d["iteration"]) if it > 0]
    axes[0].semilogy(t, dp, ".", markersize=3)
    axes[0].set_ylabel("$\\|P_j - P_{j-1}\\|_F$")
    axes[0].set_title("ADP policy iteration (Algorithm 2)")
    for i in range(4):
        axes[1].plot(d["t"], d[f"k_{i}"], label=f"$K_{i + 1}$")
    axes[1].set_ylabel("gain K")
    axes[1].legend(loc="best", ncol=4)
    axes[2].plot(d["t"], d["rank"], label="rank found")
    axes[2].plot(d["t"], d["rank_required"], "--", label="rank required, cond. (17)")
    axes[2].set_ylabel("rank")
    axes[2].set_xlabel("time (s)")
    axes[2].legend(loc="best")
    fig.tight_layout()
    fig.savefig(out)
    plt.close(fig)


FIGURES = {
    "lateral": ("ADPILOT_STATE", lateral),
    "commands": ("ADPILOT_ACTUATOR", commands),
    "gaps": ("ADPILOT_GAP", gaps),
    "adp": ("ADPILOT_ADP", adp),
}


def main():
    p = argparse.ArgumentParser(prog="plot", description=__doc__.splitlines()[0])
    p.add_argument("csvdir", help="folder written by tools/lcm/lcm2csv")
    p.add_argument("-o", "--outdir", help="output folder (default: CSVDIR)")
    p.add_argument("--only", default=",".join(FIGURES), help="comma-separated figures")
    p.add_argument("--format", default="png", choices=["png", "pdf", "svg"])
    args = p.parse_args()
    outdir = args.outdir or args.csvdir
    os.makedirs(outdir, exist_ok=True)
    plt.rcParams.update(STYLE)
    made = 0
    for name in args.only.split(","):
        if name not in FIGURES:
            sys.exit(f"plot: unknown figure '{name}' (choose from {', '.join(FIGURES)})")
        channel, fn = FIGURES[name]
        d = read(args.csvdir, channel)
        if d is None:
            print(f"plot: {name}: no {channel}.csv in {args.csvdir}, skipped", file=sys.stderr)
            continue
        out = os.path.join(outdir, f"{name}.{args.format}")
        fn(d, out)
        print(f"plot: {out}")
        made += 1
    if made == 0:
        sys.exit("plot: nothing to plot")


if __name__ == "__main__":
    main()
