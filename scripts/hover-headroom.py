#!/usr/bin/env python3
"""Static hover allocation after eq. 71's 180 s faults (issue #15).

An independent check, by linear programming (scipy's HiGHS), of how close
the ±20 % mass dispersion takes the faulted S3 vehicle to its physical
limit: maximise the common headroom t of the rotors that still make
thrust, alpha_j u_j summing to the weight (hover download +2.2 %,
docs/design-choices.md §2), zero roll, pitch and yaw moments, and
0 <= u_j <= 0.95 f_max - t (f_max = 589 N). The geometry is
campaigns/vehicles/volocopter-2x.toml's; the yaw row's d/b = 0.0560 m.
Needs numpy and scipy (not in the test venv): by hand only.

    python3 scripts/hover-headroom.py
"""
import numpy as np
from scipy.optimize import linprog

from rotor_layout import rotor_xy
fmax = 589.0
umax = 0.95 * fmax
alpha = np.ones(18)
for j in (1, 3, 14, 18, 7, 11): alpha[j-1] = 0.0
alpha[6-1] = 0.5; alpha[16-1] = 0.6
pos = np.column_stack(rotor_xy())
eps = np.array([(-1)**j for j in range(1, 19)])
def headroom(scale, download=1.022):
    W = 450*scale*9.80665*download
    n = 18
    # variables u_1..u_18, t ; maximise t
    c = np.zeros(n+1); c[-1] = -1
    Aeq = np.zeros((4, n+1)); beq = np.zeros(4)
    Aeq[0,:n] = alpha; beq[0] = W
    Aeq[1,:n] = alpha*pos[:,1]
    Aeq[2,:n] = alpha*pos[:,0]
    Aeq[3,:n] = alpha*eps*0.0560
    Aub = []; bub = []
    for j in range(n):
        if alpha[j] > 0:
            r = np.zeros(n+1); r[j] = 1; r[-1] = 1; Aub.append(r); bub.append(umax)
    bounds = [(0, umax if alpha[j] > 0 else 0) for j in range(n)] + [(None, None)]
    res = linprog(c, A_ub=np.array(Aub), b_ub=bub, A_eq=Aeq, b_eq=beq, bounds=bounds, method="highs")
    return res.x[-1] if res.status == 0 else float("nan")
for s in (1.0, 1.1, 1.17, 1.19, 1.2, 1.22, 1.24, 1.25):
    print(f"mass x{s:.2f}: headroom {headroom(s):7.1f} N (with 2.2 % download), {headroom(s, 1.0):7.1f} N (without)")
def limit(download):
    lo, hi = 1.0, 1.6  # feasible, infeasible
    for _ in range(40):
        mid = 0.5*(lo+hi)
        lo, hi = (mid, hi) if headroom(mid, download) == headroom(mid, download) else (lo, mid)
    return lo
print("no allocation at all beyond mass x%.4f (with download), x%.4f (without)" % (limit(1.022), limit(1.0)))
