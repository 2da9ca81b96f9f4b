#!/usr/bin/env python3
"""The least lift any throttles could give while holding the attitude
(issue #15, §4.5 seed 1; docs/validation.md "What the vehicle could do on
seed 1").

Reads a flight's time series (`gauntlet fly SCENARIO --seed N --timeseries
TS.parquet`) and, at each control period in a window, solves a linear
programme (scipy's HiGHS): minimise the sum of the rotor thrusts subject to
zero roll and pitch moment about the reference point, with
- a failed rotor (alpha = 0) at 0;
- a rotor the flight left without current at no less than the thrust it
  gave (eq. 23: I >= 0, so no throttle slows it faster than none);
- a powered rotor anywhere in [0, 10 kN] (as if it could drop to zero at
  once: generous to the controller).
Yaw, the rotors' in-plane forces and eq. 70's torques are left out, which
also can only lower the bound. It prints the thrust flown and the bound, in
units of the weight, with the rise above the path. Geometry: read from
campaigns/vehicles/volocopter-2x.toml (rotor_layout.py). Needs polars,
numpy and scipy (not in the test venv): by hand only.

    python3 scripts/least-lift.py TS.parquet [--from 163] [--to 171] \
        [--mass-kg 405] [--every 0.25]
"""
import argparse

import numpy as np
import polars as pl
from scipy.optimize import linprog

from rotor_layout import rotor_xy

G = 9.80665


def columns(d, prefix):
    """The per-rotor columns PREFIX01..PREFIX18, rotor 1 first."""
    return d.select([f"{prefix}{j:02d}" for j in range(1, 19)]).to_numpy()


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("timeseries")
    ap.add_argument("--from", dest="t0", type=float, default=163.0)
    ap.add_argument("--to", dest="t1", type=float, default=171.0)
    # §4.5 flies S3's vehicle: 450 kg x 0.90 (campaigns/paper/s1.toml).
    ap.add_argument("--mass-kg", type=float, default=450.0 * 0.90)
    ap.add_argument("--every", type=float, default=0.25)
    a = ap.parse_args()

    d = pl.read_parquet(a.timeseries).filter(
        (pl.col("t_s") >= a.t0) & (pl.col("t_s") <= a.t1)
    )
    x, y = rotor_xy()
    weight = a.mass_kg * G
    current = columns(d, "current_a_")
    thrust = columns(d, "thrust_n_")
    alive = columns(d, "alpha_") > 0.0
    t = d["t_s"].to_numpy()
    rise = (d["z_ref_m"] - d["z_m"]).to_numpy()
    climb = (-d["vd_m_s"]).to_numpy()
    step = max(1, int(round(a.every / (t[1] - t[0]))))
    print(" t [s]  flown [W]  least [W]  unpowered  rise [m]  climb [m/s]")
    for i in range(0, len(t), step):
        unpowered = (current[i] <= 0.0) & alive[i]
        lower = np.where(unpowered, thrust[i], 0.0)
        upper = np.where(alive[i], 1.0e4, 0.0)
        lp = linprog(
            np.ones(18),
            A_eq=np.vstack([x, y]),
            b_eq=[0.0, 0.0],
            bounds=list(zip(lower, upper)),
            method="highs",
        )
        least = lp.fun / weight if lp.success else float("nan")
        print(
            f"{t[i]:6.2f}  {thrust[i].sum() / weight:9.2f}  {least:9.2f}"
            f"  {int(unpowered.sum()):4d}/{int(alive[i].sum()):2d}"
            f"  {rise[i]:8.2f}  {climb[i]:11.2f}"
        )


if __name__ == "__main__":
    main()
