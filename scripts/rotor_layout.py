"""The rotor positions of a vehicle file, for the by-hand LP scripts
(hover-headroom.py, least-lift.py): eq. 6's rings, rotor 1 first, read
from `[[geometry.rings]]` (arm, first azimuth from the nose toward the
right, spacing), in body FRD metres from the layout's centre."""
import pathlib
import tomllib

import numpy as np

VEHICLE = pathlib.Path(__file__).resolve().parent.parent / "campaigns/vehicles/volocopter-2x.toml"


def rotor_xy(vehicle=VEHICLE):
    """(x forward, y right) of every rotor, as two arrays."""
    rings = tomllib.loads(pathlib.Path(vehicle).read_text())["geometry"]["rings"]
    beta, arm = [], []
    for ring in rings:
        for k in range(ring["count"]):
            beta.append(np.radians(ring["first_azimuth_deg"] + ring["spacing_deg"] * k))
            arm.append(ring["arm_m"])
    beta, arm = np.array(beta), np.array(arm)
    return arm * np.cos(beta), arm * np.sin(beta)
