"""The learning pipeline of one raw window in scipy, the peer of `adpilot learn --raw --repeat`.

The same steps as ident::learn_from_window (README, "Learning on the car"), written the way a
scipy user would:
  1. output-error fit of the cornering stiffness c (C_f = C_r) with scipy.optimize.least_squares
     (bounded, on log c): the continuous model of eqs. (1)-(2) at the window's mean speed is
     simulated from the applied u (zero-order hold, exact scipy.linalg.expm steps between
     events, cached per step length), the initial state solved by weighted linear least squares
     for every c (variable projection), residuals weighted by 1/sigma_fix and 1/sigma_gyro;
  2. a fixed-interval RTS smoother in numpy with the identified model over the same events, the
     states at the u rows;
  3. Algorithm 2 (tools/bench/learn_numpy.py, vectorised) on the smoothed transitions of one t_s,
     and the model-based gain from scipy.linalg.solve_discrete_are as the cross-check.
Prints one JSON object: the median microseconds of the whole pipeline, c, K, K_model.
"""
import argparse
import json
import os
import sys
import time

import numpy as np
import scipy
import scipy.linalg
import scipy.optimize
import yaml

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from learn_numpy import learn_vectorised  # noqa: E402


def read_window(path):
    """Rows of t,u,y,r,v (empty cells absent); comment lines start with '#'."""
    series = {"u": [], "y": [], "r": [], "v": []}
    header = None
    with open(path) as f:
        for line in f:
            line = line.strip()
            if not line or line.startswith("#"):
                continue
            cells = line.split(",")
            if header is None:
                header = cells
                continue
            row = dict(zip(header, cells))
            t = float(row["t"])
            for key in series:
                if row.get(key, ""):
                    series[key].append((t, float(row[key])))
    return series


def continuous_model(car, c, speed):
    m, iz, lf, lr = car["mass_kg"], car["yaw_inertia_kgm2"], car["cg_to_front_m"], car["cg_to_rear_m"]
    a = np.zeros((4, 4))
    a[0, 1] = 1.0
    a[1, 1] = -4 * c / (m * speed)
    a[1, 2] = 4 * c / m
    a[1, 3] = (-2 * c * lf + 2 * c * lr) / (m * speed)
    a[2, 3] = 1.0
    a[3, 1] = -(2 * c * lf - 2 * c * lr) / (iz * speed)
    a[3, 2] = (2 * c * lf - 2 * c * lr) / iz
    a[3, 3] = -(2 * c * lf * lf + 2 * c * lr * lr) / (iz * speed)
    b = np.array([0.0, 2 * c / m, 0.0, 2 * c * lf / iz])
    return a, b


def zoh(a, b, dt):
    e = np.zeros((5, 5))
    e[:4, :4] = a * dt
    e[:4, 4] = b * dt
    x = scipy.linalg.expm(e)
    return x[:4, :4], x[:4, 4]


class Window:
    """The window prepared for simulation: events in time order, each with its held u."""

    def __init__(self, series, ts):
        u = {}
        for t, value in series["u"]:
            u[t] = value  # of several rows at one time the last wins
        self.u_times = np.array(sorted(u))
        self.u_values = np.array([u[t] for t in self.u_times])
        t0, self.t_end = self.u_times[0], self.u_times[-1] + ts
        fixes = [(t, y) for t, y in series["y"] if t0 <= t <= self.t_end]
        gyro = [(t, r) for t, r in series["r"] if t0 <= t <= self.t_end]
        speeds = [v for t, v in series["v"] if t0 <= t <= self.t_end] or [v for _, v in series["v"]]
        self.speed = float(np.mean(speeds))
        # Events: (time, kind, value) with kind 0 = u row, 1 = fix, 2 = gyro; u rows first at a tie.
        events = [(t, 0, v) for t, v in zip(self.u_times, self.u_values)]
        events += [(t, 1, y) for t, y in fixes] + [(t, 2, r) for t, r in gyro]
        events.sort(key=lambda e: (e[0], e[1]))
        self.events = events


def propagate(window, a, b):
    """Affine state at every event: x(t_i) = phi_i x0 + f_i, and the steps (dt, held u)."""
    cache = {}
    phi, f = np.eye(4), np.zeros(4)
    t_prev, u_held = window.events[0][0], window.events[0][2]
    out = []
    for t, kind, value in window.events:
        dt = t - t_prev
        if dt > 0:
            if dt not in cache:
                cache[dt] = zoh(a, b, dt)
            p, g = cache[dt]
            phi, f = p @ phi, p @ f + g * u_held
            t_prev = t
        if kind == 0:
            u_held = value
        out.append((kind, value, phi, f))
    return out


def fit_residuals(log_c, window, car, sigma_fix, sigma_gyro):
    a, b = continuous_model(car, np.exp(log_c[0]), window.speed)
    rows, rhs = [], []
    for kind, value, phi, f in propagate(window, a, b):
        if kind == 0:
            continue
        i, s = (0, sigma_fix) if kind == 1 else (3, sigma_gyro)
        rows.append(phi[i] / s)
        rhs.append((value - f[i]) / s)
    g, z = np.array(rows), np.array(rhs)
    x0 = np.linalg.lstsq(g, z, rcond=None)[0]
    return z - g @ x0


def rts_states(window, a, b, sigma_fix, sigma_gyro, ts, initial_std=1.0, relative_noise=2e-10):
    """Forward Kalman filter over the events, backward RTS pass; the states at the u rows.

    Process noise relative to the fixes' variance, as adpilot's: q * sigma_fix^2 / t_s per s."""
    process_noise = relative_noise * sigma_fix**2 / ts
    cache = {}
    x, p = np.zeros(4), np.eye(4) * initial_std**2
    xs_f, ps_f, xs_p, ps_p, steps = [], [], [], [], []
    t_prev, u_held = window.events[0][0], window.events[0][2]
    for t, kind, value in window.events:
        dt = t - t_prev
        phi = np.eye(4)
        if dt > 0:
            if dt not in cache:
                cache[dt] = zoh(a, b, dt)
            phi, g = cache[dt]
            x = phi @ x + g * u_held
            p = phi @ p @ phi.T + np.eye(4) * process_noise * dt
            t_prev = t
        xs_p.append(x.copy())
        ps_p.append(p.copy())
        steps.append(phi)
        if kind == 0:
            u_held = value
        else:
            i, s = (0, sigma_fix) if kind == 1 else (3, sigma_gyro)
            k = p[:, i] / (p[i, i] + s * s)
            x = x + k * (value - x[i])
            p = p - np.outer(k, p[i])
        xs_f.append(x.copy())
        ps_f.append(p.copy())
    xs = [None] * len(xs_f)
    xs[-1] = xs_f[-1]
    for n in range(len(xs_f) - 2, -1, -1):
        c = ps_f[n] @ steps[n + 1].T @ np.linalg.pinv(ps_p[n + 1])
        xs[n] = xs_f[n] + c @ (xs[n + 1] - xs_p[n + 1])
    return np.array([x for x, e in zip(xs, window.events) if e[1] == 0])


def pipeline(series, car, ts, q, r, k0, c0, sigma_fix, sigma_gyro):
    window = Window(series, ts)
    fit = scipy.optimize.least_squares(
        fit_residuals, [np.log(c0)], args=(window, car, sigma_fix, sigma_gyro),
        bounds=([np.log(c0 / 20)], [np.log(c0 * 20)]), x_scale=[1.0], xtol=1e-10)
    c = float(np.exp(fit.x[0]))
    a, b = continuous_model(car, c, window.speed)
    states = rts_states(window, a, b, sigma_fix, sigma_gyro, ts)
    ad, bd = zoh(a, b, ts)
    bd = bd.reshape(4, 1)
    p = scipy.linalg.solve_discrete_are(ad, bd, q, r)
    k_model = np.linalg.solve(r + bd.T @ p @ bd, bd.T @ p @ ad)
    dts = np.diff(window.u_times)
    keep = np.abs(dts - ts) <= 0.25 * ts
    x, x_next = states[:-1][keep], states[1:][keep]
    u = window.u_values[:-1][keep].reshape(-1, 1)
    k, _, iterations = learn_vectorised(x, u, x_next, k0, 1e-9, 30)
    return c, k, k_model, iterations, fit.nfev


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("window", help="a raw learning window (CSV t,u,y,r,v)")
    ap.add_argument("--config", required=True, help="the simulator configuration (vehicle, control)")
    ap.add_argument("--sigma-fix", type=float, default=0.02)
    ap.add_argument("--sigma-gyro", type=float, default=0.02)
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    config = yaml.safe_load(open(a.config))
    car, control = config["vehicle"], config["control"]
    ts = float(control["sample_time_s"])
    q = np.diag([float(v) for v in control["q_diag"]])
    r = np.diag([float(v) for v in control["r_diag"]])
    k0 = np.array([float(v) for v in control["k0"]]).reshape(1, 4)
    series = read_window(a.window)
    times = []
    for _ in range(a.repeat):
        t0 = time.perf_counter()
        c, k, k_model, iterations, nfev = pipeline(series, car, ts, q, r, k0,
                                                   float(car["cornering_front_n_per_rad"]),
                                                   a.sigma_fix, a.sigma_gyro)
        times.append((time.perf_counter() - t0) * 1e6)
    print(json.dumps({"us_per_pipeline": float(np.median(times)), "repeat": a.repeat, "c": c,
                      "K": k.ravel().tolist(), "K_model": k_model.ravel().tolist(),
                      "iterations": iterations, "fit_evaluations": int(nfev),
                      "scipy": scipy.__version__, "numpy": np.__version__}))


if __name__ == "__main__":
    main()
