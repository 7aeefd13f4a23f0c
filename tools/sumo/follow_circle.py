"""SUMO co-simulation of the report's circle test (Fig. 24) with our learned follower in the loop.

SUMO drives the leader (and other traffic) on a two-lane ring road: centre (50, 50), lanes of
3.2 m at radii 48.4 m (inner) and 51.6 m (outer), leader in the outer lane at 20 m/s. Every SUMO
step this tool reads the leader (position, angle, speed), evaluates the follower controller
u = û_d + μᵀΦ_α learned by `adpilot follow --scenario circle --json` (weights read from that JSON),
integrates the follower with the CommonRoad single-track model (package vehicle_dynamics_st,
vehicle 1, δ as input, load transfer and input limits off as in `adpilot follow`), and writes it
into SUMO with moveToXY (keepRoute=2) and setSpeed, as the CommonRoad-SUMO interface does. The
follower starts in the inner lane at the desired spacing, as in the C++ scenario. It prints J
(Q = 10 I6, R = I2) beside the C++ simulator's J_learned.

Set-up, in the project's Python (tools/install-deps makes .venv; nothing here is needed by the
C++ build or CI):
  .venv/bin/pip install eclipse-sumo==1.28.0 traci==1.28.0 commonroad-vehicle-models==3.0.2
  build/apps/adpilot follow --scenario circle --json > circle.json
  tools/python tools/sumo/follow_circle.py --weights circle.json [--gui] [--csv out.csv]

The controller code here is a line-by-line port of include/adpilot/follow/{geometry,basis,
feedforward,controller}.hpp (learned policy only); the numbers of both implementations are
compared at the end.

Checks: `--leader kinematic` feeds the controller the exact C++ leader instead of SUMO's and
reproduces `adpilot follow`'s J_learned to all printed digits (41.7472), so the port is exact and
any difference in the default mode comes from SUMO's leader. Two set-up bugs made that leader
differ from the C++ one (J was 157.5): SUMO's lane-change model moved the leader to the inner
lane (r = 48.4 m) after ~1.2 s while the follower was told kappa = 1/51.6 m (fixed: lane-change
mode 0 for the leader), and netconvert gives both lanes the centre line's length, so the leader
covered 20*161.7/157.0 = 20.6 m/s of road at getSpeed() = 20 (fixed: the edges get the outer
lane's polyline length). What remains (J 42.20 vs 41.75) is the ring's polyline and the short
junction gaps at the two nodes (the leader's road speed averages 20.012 m/s).
SUMO's angle wraps at 360 deg, so the leader's yaw is unwrapped before e3 is formed. The loop
stops at the first non-finite state (SUMO would spin inside moveToXY on NaN coordinates).
"""
import argparse
import json
import math
import os
import subprocess
import sys
import tempfile

import numpy as np

R_CENTRE = 50.0
LANE_W = 3.2
R_OUTER = R_CENTRE + LANE_W / 2  # 51.6 m, the leader's lane
CX, CY = 50.0, 50.0
LENGTH = 4.298  # vehicle 1
V_MIN = 0.1


def guard(v):
    if not math.isfinite(v):
        return V_MIN
    if abs(v) < V_MIN:
        return -V_MIN if v < 0 else V_MIN
    return v


# --- geometry (39)-(43) -------------------------------------------------------------------
def spacing(v_f, ds=5.0, ts=1.0):
    return ds + max(v_f, 0.0) * ts


def errors(lead, fol, beta_d):
    """lead/fol: dict x, y, yaw, v, w, beta (+ kappa for the leader). Returns e (6,)."""
    d = spacing(fol["v"])
    k = lead["kappa"]
    s = k * d * d / (1.0 + math.sqrt(1.0 + k * k * d * d))
    gamma = math.atan(k * d)
    cl = lead["yaw"] + lead["beta"]
    cf = fol["yaw"] + fol["beta"]
    sx, sy = lead["x"] + s * math.sin(cl), lead["y"] - s * math.cos(cl)
    hx, hy = fol["x"] + d * math.cos(cf), fol["y"] + d * math.sin(cf)
    e1, e2 = sx - hx, sy - hy
    psi = cf + gamma
    c, sn = math.cos(psi), math.sin(psi)
    return np.array([c * e1 + sn * e2, -sn * e1 + c * e2, (cl - gamma) - cf,
                     lead["v"] - fol["v"], lead["w"] - fol["w"], beta_d - fol["beta"]])


def follower_from_errors(lead, e, beta_d):
    f = {"v": lead["v"] - e[3], "w": lead["w"] - e[4], "beta": beta_d - e[5]}
    d = spacing(f["v"])
    k = lead["kappa"]
    gamma = math.atan(k * d)
    s = k * d * d / (1.0 + math.sqrt(1.0 + k * k * d * d))
    cl = lead["yaw"] + lead["beta"]
    cf = cl - gamma - e[2]
    psi = cf + gamma
    c, sn = math.cos(psi), math.sin(psi)
    e1, e2 = c * e[0] - sn * e[1], sn * e[0] + c * e[1]
    sx, sy = lead["x"] + s * math.sin(cl), lead["y"] - s * math.cos(cl)
    f["x"] = sx - e1 - d * math.cos(cf)
    f["y"] = sy - e2 - d * math.sin(cf)
    f["yaw"] = cf - f["beta"]
    return f


# --- basis and feedforward ----------------------------------------------------------------
def phi_alpha(e, v_l):
    v_f = guard(v_l - e[3])
    c1, s1 = 1.0 - math.cos(e[2]), math.sin(e[2])
    out = [e[i] * e[j] for i in range(6) for j in range(i, 6)]
    out += list(e)
    for i in range(6):
        out += [e[i] * c1, e[i] * s1]
    out += [e[i] / v_f for i in (3, 4, 5)]
    out.append(1.0)
    return np.array(out)


def feedforward(wf, wg, v_l, w_l):
    v = guard(v_l)
    f = wf @ np.array([w_l / v, w_l, w_l / (v * v)])
    g = (wg @ np.array([1.0, 1.0 / v])).reshape(2, 2, order="F")
    x = -np.linalg.solve(g, f)
    return x[0], x[1]  # u_2,d, beta_d


# --- SUMO network ---------------------------------------------------------------------------
def _lane_shape_length(net_xml, lane_id):
    """Polyline length of one lane's shape in a SUMO .net.xml."""
    import xml.etree.ElementTree as ET
    for lane in ET.parse(net_xml).getroot().iter("lane"):
        if lane.get("id") == lane_id:
            pts = np.array([[float(c) for c in p.split(",")] for p in lane.get("shape").split()])
            return float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))
    raise RuntimeError(f"lane {lane_id} not in {net_xml}")


def write_network(folder, sumo_home, points=200, fix_lane_length=True):
    """Two-lane ring road. SUMO gives every lane of an edge the edge's length (here the centre
    line's, ~pi*50 m) and moves vehicles in lane-position units, so on the outer lane (r = 51.6 m)
    a vehicle at getSpeed() = 20 m/s really covers 20*51.6/50 = 20.64 m/s of road. With
    fix_lane_length the edges get the outer lane's own polyline length (netconvert is run twice),
    so the leader's lane position is its arc length and getSpeed() is its true speed."""
    def arc(a0, a1):
        return " ".join(f"{CX + R_CENTRE * math.cos(a):.4f},{CY + R_CENTRE * math.sin(a):.4f}"
                        for a in np.linspace(a0, a1, points))
    netconvert = os.path.join(sumo_home, "bin", "netconvert")

    def build(length_attr):
        with open(os.path.join(folder, "ring.nod.xml"), "w") as f:
            f.write(f'<nodes><node id="s" x="{CX}" y="{CY - R_CENTRE}"/>'
                    f'<node id="n" x="{CX}" y="{CY + R_CENTRE}"/></nodes>\n')
        with open(os.path.join(folder, "ring.edg.xml"), "w") as f:
            f.write('<edges>'
                    f'<edge id="east" from="s" to="n" numLanes="2" width="{LANE_W}" speed="40" '
                    f'spreadType="center"{length_attr} shape="{arc(-math.pi / 2, math.pi / 2)}"/>'
                    f'<edge id="west" from="n" to="s" numLanes="2" width="{LANE_W}" speed="40" '
                    f'spreadType="center"{length_attr} shape="{arc(math.pi / 2, 3 * math.pi / 2)}"/>'
                    '</edges>\n')
        subprocess.run([netconvert, "-n", "ring.nod.xml", "-e", "ring.edg.xml", "-o",
                        "ring.net.xml", "--offset.disable-normalization", "true",
                        "--no-turnarounds", "true", "--no-internal-links", "true"],
                       cwd=folder, check=True, stdout=subprocess.DEVNULL)

    build("")
    net = os.path.join(folder, "ring.net.xml")
    centre_len = _lane_shape_length(net, "east_1"), _lane_shape_length(net, "east_0")
    if fix_lane_length:
        build(f' length="{centre_len[1]:.6f}"')
    with open(os.path.join(folder, "ring.rou.xml"), "w") as f:
        f.write(f'<routes><vType id="car" length="{LENGTH}" width="1.674" minGap="2.5" '
                f'accel="3" decel="6" sigma="0"/>'
                '<route id="loop" edges="east west east west east west"/>'
                f'<vehicle id="leader" type="car" route="loop" depart="0" departLane="0" '
                f'departPos="{LENGTH / 2}" departSpeed="20"/>'
                '<vehicle id="traffic" type="car" route="loop" depart="0" departLane="1" '
                'departPos="120" departSpeed="18"/>'
                '</routes>\n')
    with open(os.path.join(folder, "ring.sumocfg"), "w") as f:
        f.write('<configuration><input><net-file value="ring.net.xml"/>'
                '<route-files value="ring.rou.xml"/></input></configuration>\n')
    lane_len = {}
    import xml.etree.ElementTree as ET
    for lane in ET.parse(net).getroot().iter("lane"):
        lane_len[lane.get("id")] = float(lane.get("length"))
    return {"outer_shape_m": centre_len[1], "inner_shape_m": centre_len[0],
            "east_0_length_m": lane_len["east_0"]}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--weights", required=True, help="JSON of adpilot follow --scenario circle --json")
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--step", type=float, default=0.01, help="SUMO step [s]")
    ap.add_argument("--control-step", type=float, default=0.0005,
                    help="controller and plant step inside a SUMO step [s] (adpilot follow: 0.0005)")
    ap.add_argument("--gui", action="store_true")
    ap.add_argument("--leader", choices=["sumo", "kinematic"], default="sumo",
                    help="sumo: the controller hears SUMO's leader (default); kinematic: it hears "
                         "the exact C++ leader (circle r = 51.6 m, 20 m/s) instead, which checks "
                         "this port against adpilot follow (SUMO then only displays the follower)")
    ap.add_argument("--points", type=int, default=200,
                    help="points of the ring's polyline per half circle (default 200)")
    ap.add_argument("--no-lane-length-fix", action="store_true",
                    help="keep netconvert's lane length (the centre line's): the leader then "
                         "runs 51.6/50 too fast (the old behaviour, J = 157.5)")
    ap.add_argument("--csv", help="write t, leader x/y, follower x/y and e1..e6")
    a = ap.parse_args()
    try:
        import sumo
        import traci
        from vehiclemodels.parameters_vehicle1 import parameters_vehicle1
        from vehiclemodels.vehicle_dynamics_st import vehicle_dynamics_st
    except ImportError as exc:
        sys.exit(f"missing package ({exc}); see the set-up lines in --help")
    with open(a.weights) as f:
        d = json.load(f)
    if d.get("scenario") != "circle":
        sys.exit("--weights must be the output of adpilot follow --scenario circle --json")
    wf = np.array(d["training"]["W_f"])
    wg = np.array(d["training"]["W_g"])
    mu = np.array(d["training"]["mu"])

    p = parameters_vehicle1()
    p.h_s = 0.0  # no load transfer: the report's (34), as adpilot follow's default plant
    p.longitudinal.a_max = 1e9  # input limits off, as adpilot follow's default plant
    p.longitudinal.v_switch = 1e9
    p.longitudinal.v_max = 1e9
    p.longitudinal.v_min = -1e9

    def plant_step(x, a_cmd, delta, dt, n=10):
        h = dt / n
        x = np.array(x, dtype=float)
        for _ in range(n):
            x[2] = delta
            f = lambda z: np.array(vehicle_dynamics_st(list(z), [0.0, a_cmd], p))
            k1 = f(x); k2 = f(x + h / 2 * k1); k3 = f(x + h / 2 * k2); k4 = f(x + h * k3)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        x[2] = delta
        return x

    folder = tempfile.mkdtemp(prefix="adpilot_sumo_")
    net_info = write_network(folder, sumo.SUMO_HOME, a.points, not a.no_lane_length_fix)
    binary = os.path.join(sumo.SUMO_HOME, "bin", "sumo-gui" if a.gui else "sumo")
    traci.start([binary, "-c", os.path.join(folder, "ring.sumocfg"), "--step-length", str(a.step),
                 "--no-step-log", "true", "--collision.action", "warn"])
    traci.simulationStep()  # insert the leader and the traffic
    traci.vehicle.setSpeedMode("leader", 0)
    # The C++ leader keeps the outer lane; SUMO's LC2013 would otherwise move it to the inner
    # lane (r = 48.4 m) after ~1.2 s, while the follower is told kappa = 1/51.6 m.
    traci.vehicle.setLaneChangeMode("leader", 0)
    traci.vehicle.setSpeed("leader", 20.0)

    last_yaw = [None]
    t_now = [0.0]

    def kinematic_leader(t_s):
        # The C++ scenario's leader: circle_path(50, 50, 51.6) from (50, -1.6) heading east.
        ang = -math.pi / 2 + 20.0 * t_s / R_OUTER
        return {"x": CX + R_OUTER * math.cos(ang), "y": CY + R_OUTER * math.sin(ang),
                "yaw": ang + math.pi / 2, "v": 20.0, "w": 20.0 / R_OUTER, "beta": 0.0,
                "kappa": 1.0 / R_OUTER}

    def leader_state():
        if a.leader == "kinematic":
            return kinematic_leader(t_now[0])
        fx, fy = traci.vehicle.getPosition("leader")  # front bumper
        yaw = math.radians(90.0 - traci.vehicle.getAngle("leader"))
        if last_yaw[0] is not None:  # SUMO's angle wraps at 360°; e3 needs a continuous yaw
            yaw += 2 * math.pi * round((last_yaw[0] - yaw) / (2 * math.pi))
        last_yaw[0] = yaw
        v = traci.vehicle.getSpeed("leader")
        return {"x": fx - LENGTH / 2 * math.cos(yaw), "y": fy - LENGTH / 2 * math.sin(yaw),
                "yaw": yaw, "v": v, "w": v / R_OUTER, "beta": 0.0, "kappa": 1.0 / R_OUTER}

    lead = leader_state()
    u2d, beta_d = feedforward(wf, wg, lead["v"], lead["w"])
    f0 = follower_from_errors(lead, np.zeros(6), beta_d)
    course = f0["yaw"] + f0["beta"]
    f0["x"] -= LANE_W * math.sin(course)  # one lane inside, as the C++ scenario
    f0["y"] += LANE_W * math.cos(course)
    x = np.array([f0["x"], f0["y"], 0.0, f0["v"], f0["yaw"], f0["w"], f0["beta"]])
    traci.vehicle.add("av", "loop", typeID="car", departLane="1", departPos="1")
    traci.vehicle.setSpeedMode("av", 0)
    traci.vehicle.setLaneChangeMode("av", 0)

    # SUMO steps at --step; our controller runs at --control-step in between, with the leader
    # dead-reckoned from its last SUMO state (constant speed and turn rate), as a V2V receiver
    # would. The learned high-gain policy needs the fast rate: at 200 Hz it is unstable.
    q, cost, rows, t = 10.0, 0.0, [], 0.0
    geo_speeds = []  # the leader's distance per step / step: its speed on the road
    steps = int(round(a.duration / a.step))
    sub = max(1, int(round(a.step / a.control_step)))
    h = a.step / sub
    for _ in range(steps):
        for j in range(sub):
            tau = j * h
            lp = dict(lead)
            if abs(lead["w"]) > 1e-12:
                r = lead["v"] / lead["w"]
                lp["x"] = lead["x"] + r * (math.sin(lead["yaw"] + lead["w"] * tau) - math.sin(lead["yaw"]))
                lp["y"] = lead["y"] + r * (math.cos(lead["yaw"]) - math.cos(lead["yaw"] + lead["w"] * tau))
            else:
                lp["x"] = lead["x"] + lead["v"] * tau * math.cos(lead["yaw"])
                lp["y"] = lead["y"] + lead["v"] * tau * math.sin(lead["yaw"])
            lp["yaw"] = lead["yaw"] + lead["w"] * tau
            fol = {"x": x[0], "y": x[1], "yaw": x[4], "v": x[3], "w": x[5], "beta": x[6]}
            u2d, beta_d = feedforward(wf, wg, lp["v"], lp["w"])
            e = errors(lp, fol, beta_d)
            ue = mu.T @ phi_alpha(e, lp["v"])
            cost += h * (q * e @ e + ue @ ue)
            if j == 0:
                rows.append([t, lp["x"], lp["y"], x[0], x[1], *e])
            x = plant_step(x, ue[0], u2d + ue[1], h, n=1)
        if not np.all(np.isfinite(x)):
            # Never hand SUMO non-finite coordinates (it then spins inside moveToXY).
            print(f"follower state became non-finite at t = {t:.3f} s; stopping", file=sys.stderr)
            break
        yaw = x[4]
        traci.vehicle.moveToXY("av", "", -1, x[0] + LENGTH / 2 * math.cos(yaw),
                               x[1] + LENGTH / 2 * math.sin(yaw), 90.0 - math.degrees(yaw),
                               keepRoute=2)
        traci.vehicle.setSpeed("av", max(x[3], 0.0))
        traci.simulationStep()
        t += a.step
        t_now[0] = t
        prev = lead
        lead = leader_state()
        geo_speeds.append(math.hypot(lead["x"] - prev["x"], lead["y"] - prev["y"]) / a.step)
    lane = traci.vehicle.getLaneID("av")
    traci_speed = [traci.vehicle.getSpeed("leader")]
    gap = traci.vehicle.getLeader("av", 100.0)
    traci.close()
    if a.csv:
        with open(a.csv, "w") as f:
            f.write("t,xL,yL,xF,yF,z1,z2,e3,e4,e5,e6\n")
            for r in rows:
                f.write(",".join(f"{v:.10g}" for v in r) + "\n")
    print(f"SUMO {a.duration:g} s at {a.step:g} s steps (control {h:g} s), leader: {a.leader}, "
          f"follower lane at the end: {lane}, SUMO leader gap: {gap}")
    print(f"ring: outer lane polyline {net_info['outer_shape_m']:.3f} m, SUMO lane length "
          f"{net_info['east_0_length_m']:.3f} m per half circle; leader speed on the road "
          f"{np.mean(geo_speeds):.4f} m/s (getSpeed {traci_speed[0]:.4f})")
    print(f"J (Q = 10 I6, R = I2): SUMO co-simulation {cost:.4f}, adpilot follow "
          f"{d['J_learned']:.4f} (report 43.6067)")
    print("final e:", " ".join(f"{v:.4g}" for v in rows[-1][5:]))


if __name__ == "__main__":
    main()
