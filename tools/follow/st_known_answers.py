"""Known-answer vectors for tests/model/test_single_track.cpp.

Evaluates vehicle_dynamics_st of the `commonroad-vehicle-models` package (version 3.0.2, pinned:
`.venv/bin/pip install commonroad-vehicle-models==3.0.2`, then `tools/python` this file) with
parameters_vehicle1 at a few states and inputs (normal range, load transfer, both input
constraints active, the low-speed switch) and prints them as C++ initialisers. Re-run it and paste the output if the vectors need to change.
"""
import importlib.metadata

from vehiclemodels.parameters_vehicle1 import parameters_vehicle1
from vehiclemodels.vehicle_dynamics_st import vehicle_dynamics_st

CASES = [
    # (state x1..x7 = sx, sy, delta, v, psi, psi_dot, beta), (u1 = steering rate, u2 = accel)
    ([1.0, 2.0, 0.05, 20.0, 0.3, 0.38, -0.006], [0.1, 0.0]),   # cornering, no load transfer
    ([-3.0, 4.0, -0.02, 12.5, 1.2, -0.1, 0.02], [-0.2, 1.2]),  # load transfer (u2 h != 0)
    ([0.0, 0.0, 0.91, 8.0, -2.0, 0.5, 0.05], [0.3, -3.0]),     # delta at max, steering rate > 0 -> 0
    ([5.0, -1.0, 0.1, 30.0, 0.0, 0.05, 0.001], [0.9, 9.0]),    # v_delta clipped to 0.4, a to a_max v_sw / v
    ([0.0, 0.0, 0.2, 0.05, 0.4, 0.1, 0.03], [0.2, 0.5]),       # |v| < 0.1: kinematic (CoG) switch
    ([2.0, 3.0, -0.3, -0.05, 3.0, -0.2, -0.04], [-0.5, -20.0]),  # low-speed, both clipped
]


def main():
    version = importlib.metadata.version("commonroad-vehicle-models")
    p = parameters_vehicle1()
    print(f"// commonroad-vehicle-models {version}, vehicle_dynamics_st, parameters_vehicle1")
    print(f"// mu = {p.tire.p_dy1!r}, p_ky1 = {p.tire.p_ky1!r}, h_s = {p.h_s!r}")
    for x, u in CASES:
        f = vehicle_dynamics_st(x, u, p)
        fmt = lambda v: ", ".join(f"{float(a):.17g}" for a in v)
        print(f"    {{{{{fmt(x)}}},\n     {{{fmt(u)}}},\n     {{{fmt(f)}}}}},")


if __name__ == "__main__":
    main()
