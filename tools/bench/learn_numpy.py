"""The same full-state learning (the report's Algorithm 2) in numpy, the peer of `adpilot bench`.

Reads the CSV that `adpilot bench` reads (k,x1..xn,u1..um) and solves eq. (16) with
numpy.linalg.lstsq every iteration, in one of two ways:
  vectorised (default): the columns of Psi_j that do not depend on K (the quadratic
      differences, x (x) u, vecv(u)) built once with array operations, the K-dependent ones
      per iteration with array operations, one lstsq per iteration: the strongest plain-numpy
      peer;
  rows: Psi_j rebuilt row by row in Python every iteration, the straightforward way (labelled
      as such in tools/run-bench).
Prints one JSON object: the median microseconds from the samples to K, the gain, the iterations.
"""
import argparse
import json
import sys
import time

import numpy as np


def vecv(v):
    n = len(v)
    return np.array([v[i] * v[j] for i in range(n) for j in range(i, n)])


def unvecs(p, n):
    out = np.zeros((n, n))
    c = 0
    for i in range(n):
        for j in range(i, n):
            out[i, j] = out[j, i] = p[c] if i == j else p[c] / 2
            c += 1
    return out


def iterate(psi_of, k0, n, m, eps, max_iterations):
    """Policy iteration: psi_of(K) gives Psi_j and the right-hand side of eq. (16) for K."""
    dn = n * (n + 1) // 2
    k = k0.copy()
    p_prev = None
    for j in range(max_iterations):
        psi, rhs = psi_of(k)
        theta = np.linalg.lstsq(psi, rhs, rcond=None)[0]
        p = unvecs(theta[:dn], n)
        g = theta[dn:dn + n * m].reshape((m, n), order="F")
        h = unvecs(theta[dn + n * m:], m)
        k = np.linalg.solve(np.eye(m) + h, g)
        if p_prev is not None and np.linalg.norm(p - p_prev) < eps:
            return k, p, j + 1
        p_prev = p
    return k, p, max_iterations


def learn(x, u, x_next, k0, eps, max_iterations):
    """Psi_j rebuilt row by row in Python every iteration."""
    def psi_of(k):
        kx = x @ k.T
        delta = np.array([vecv(b) - vecv(a) for a, b in zip(x, x_next)])
        ixu = np.array([np.kron(a, b) for a, b in zip(x, u)])
        ixkx = np.array([np.kron(a, b) for a, b in zip(x, kx)])
        ikx = np.array([vecv(b) for b in kx])
        iuu = np.array([vecv(b) for b in u])
        psi = np.hstack([delta, -2 * ixu - 2 * ixkx, ikx - iuu])
        return psi, -(np.einsum("ij,ij->i", x, x) + np.einsum("ij,ij->i", kx, kx))
    return iterate(psi_of, k0, x.shape[1], u.shape[1], eps, max_iterations)


def learn_vectorised(x, u, x_next, k0, eps, max_iterations):
    """The K-independent columns once, the rest with array operations per iteration."""
    n, m = x.shape[1], u.shape[1]
    iu, ju = np.triu_indices(n)
    ium, jum = np.triu_indices(m)
    delta = x_next[:, iu] * x_next[:, ju] - x[:, iu] * x[:, ju]
    ixu = (x[:, :, None] * u[:, None, :]).reshape(len(x), n * m)
    iuu = u[:, ium] * u[:, jum]
    xqx = np.einsum("ij,ij->i", x, x)

    def psi_of(k):
        kx = x @ k.T
        ixkx = (x[:, :, None] * kx[:, None, :]).reshape(len(x), n * m)
        ikx = kx[:, ium] * kx[:, jum]
        psi = np.hstack([delta, -2 * ixu - 2 * ixkx, ikx - iuu])
        return psi, -(xqx + np.einsum("ij,ij->i", kx, kx))
    return iterate(psi_of, k0, n, m, eps, max_iterations)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("csv")
    ap.add_argument("--k0", required=True, help="comma-separated initial gain")
    ap.add_argument("--repeat", type=int, default=50)
    ap.add_argument("--eps", type=float, default=1e-9)
    ap.add_argument("--max-iterations", type=int, default=30)
    ap.add_argument("--impl", choices=["vectorised", "rows"], default="vectorised")
    a = ap.parse_args()
    data = np.genfromtxt(a.csv, delimiter=",", names=True)
    names = data.dtype.names
    xs = [c for c in names if c.startswith("x")]
    us = [c for c in names if c.startswith("u")]
    x_all = np.stack([data[c] for c in xs], 1)
    u_all = np.stack([data[c] for c in us], 1)
    x, u, x_next = x_all[:-1], u_all[:-1], x_all[1:]
    k0 = np.array([float(v) for v in a.k0.split(",")]).reshape(len(us), len(xs))
    run = learn_vectorised if a.impl == "vectorised" else learn
    times = []
    for _ in range(a.repeat):
        t0 = time.perf_counter()
        k, p, iterations = run(x, u, x_next, k0, a.eps, a.max_iterations)
        times.append((time.perf_counter() - t0) * 1e6)
    print(json.dumps({"samples": len(x), "repeat": a.repeat, "us_per_learning": float(np.median(times)),
                      "iterations": iterations, "K": k.ravel().tolist(), "impl": a.impl,
                      "numpy": np.__version__}))


if __name__ == "__main__":
    sys.exit(main())
