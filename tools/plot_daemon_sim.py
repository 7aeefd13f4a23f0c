"""Plots an `adpilotd --sim --csv FILE` run: the car's path across the lanes, the lateral error
x1 (estimate and truth) with the manoeuvre phases, the steering, the gaps to the scripted
neighbours, and (platoon scenario) the distance to the leader against the spacing of eq. (39).

    tools/plot_daemon_sim.py results/daemon_learn_and_change.csv -o results/daemon_learn_and_change.png
"""
import argparse
import csv

PHASES = {0: "keep", 1: "wait", 2: "change", 3: "abort", 4: "follow"}
PHASE_COLOURS = {1: "#fff3c4", 2: "#d6eaff", 3: "#ffd6d6", 4: "#dff5df"}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("csv")
    ap.add_argument("-o", "--output", default="daemon_sim.png")
    ap.add_argument("--lane-width", type=float, default=0.3, help="lane width in m (default 0.3)")
    a = ap.parse_args()
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with open(a.csv) as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise SystemExit(f"{a.csv}: no rows")
    col = lambda name: [float(r[name]) for r in rows]
    t = col("t_s")
    phase = [int(r["phase"]) for r in rows]
    neighbours = sorted({k[1:].split("_")[0] for k in rows[0] if k.startswith("n") and k.endswith("_s_m")})

    platoon = "platooning" in rows[0] and any(r["platooning"] == "1" for r in rows)
    fig, ax = plt.subplots(5 if platoon else 4, 1, figsize=(8, 12.5 if platoon else 10),
                           sharex=False)
    # Phase shading on the time axes.
    def shade(axis):
        start = 0
        for i in range(1, len(rows) + 1):
            if i == len(rows) or phase[i] != phase[start]:
                if phase[start] in PHASE_COLOURS:
                    axis.axvspan(t[start], t[i - 1], color=PHASE_COLOURS[phase[start]], lw=0)
                start = i

    ax[0].plot(col("X_m"), col("Y_m"), color="tab:blue", label="car (true)")
    for lane in range(2):
        ax[0].axhline(lane * a.lane_width, color="gray", ls="--", lw=0.8)
    ax[0].axhline(1.5 * a.lane_width, color="k", lw=0.8)
    ax[0].axhline(-0.5 * a.lane_width, color="k", lw=0.8)
    ax[0].set_xlabel("X (m)")
    ax[0].set_ylabel("Y (m)")
    ax[0].set_title("path across the lanes (dashed: lane centres)")

    shade(ax[1])
    ax[1].plot(t, col("x1"), label="$x_1$ estimate", color="tab:blue")
    ax[1].plot(t, col("x1_true"), label="$x_1$ true", color="k", ls=":")
    ax[1].set_ylabel("$x_1$ to the target lane (m)")
    ax[1].legend(loc="upper right")
    ax[1].set_title("lateral error; shading: " + ", ".join(
        f"{PHASES[p]}" for p in sorted(PHASE_COLOURS)) + " (yellow, blue, red, green)")

    shade(ax[2])
    ax[2].plot(t, col("u_rad"), label="u request", color="tab:red")
    ax[2].plot(t, col("steering_rad"), label="steering applied", color="k", lw=0.7)
    ax[2].set_ylabel("steering (rad)")
    ax[2].legend(loc="upper right")

    shade(ax[3])
    ego = col("ego_s_m")
    for n in neighbours:
        s = col(f"n{n}_s_m")
        lane = int(float(rows[0][f"n{n}_lane"]))
        ax[3].plot(t, [si - ei for si, ei in zip(s, ego)], label=f"vehicle {n} (lane {lane})")
    ax[3].axhline(0.0, color="k", lw=0.6)
    ax[3].set_ylabel("gap to the car (m)")
    ax[3].set_xlabel("t (s)")
    ax[3].legend(loc="upper right")
    if platoon:
        on = [r["platooning"] == "1" for r in rows]
        tp = [ti for ti, o in zip(t, on) if o]
        pick = lambda name: [float(r[name]) for r, o in zip(rows, on) if o]
        shade(ax[4])
        ax[4].plot(tp, pick("leader_distance_m"), label="distance to the leader (true)")
        ax[4].plot(tp, pick("spacing_m"), label="spacing d = $d_s$ + v $t_h$ (39)", ls="--")
        ax[4].plot(tp, pick("speed_command_mps"), label="speed command (m/s)", color="k", lw=0.7)
        ax[4].set_ylabel("platoon (m, m/s)")
        ax[4].set_xlabel("t (s)")
        ax[4].legend(loc="upper right")
    for axis in ax[1:]:
        axis.set_xlim(t[0], t[-1])
    fig.tight_layout()
    fig.savefig(a.output, dpi=110)
    print(f"wrote {a.output}")


if __name__ == "__main__":
    main()
