"""Joint configurations whose flange poses the tests use as targets (all on
the branch of the home configuration: q2 > 0, q4 < 0, q6 > 0), in degrees.
The properties the tests rely on are re-checked in the tests themselves
with the numpy model."""

import numpy as np

HOME_DEG = [0.0, 30.0, 0.0, -60.0, 0.0, 60.0, 0.0]

# Tracking waypoints, a tour in front of the robot.
TOUR_DEG = [
    [20.0, 45.0, 10.0, -70.0, 10.0, 50.0, 0.0],
    [-25.0, 55.0, -15.0, -80.0, -10.0, 40.0, 30.0],
    [0.0, 35.0, 0.0, -95.0, 0.0, 65.0, -20.0],
    [35.0, 60.0, 20.0, -55.0, 15.0, 70.0, 45.0],
]

# Optimality: the self-motion of each pose has one admissible interval
# (joint limits less 2°) with one clearly best μ peak inside it. OPT_D has a
# second, lower peak (0.080 vs 0.102): the node must end on the higher one.
OPT_DEG = {
    "A": [28.96, 92.12, 59.83, -57.43, 28.6, 74.34, 9.7],
    "C": [-82.52, 66.18, 29.06, -66.94, -38.9, 68.22, -9.51],
    "D": [102.04, 28.54, -65.48, -48.63, -18.72, 91.73, -21.38],
}


def rad(q_deg):
    return np.radians(np.asarray(q_deg, dtype=float))

# Chattering: two interior μ peaks within 0.3% of each other (0.1262 vs
# 0.1259) separated by a 7% valley, on one admissible interval.
TIE_DEG = [-10.79, 29.35, -3.18, -75.34, 4.0, 79.84, -128.92]
