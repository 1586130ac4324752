"""The controller's choices and the paper's gains (wdpr.controller), in a module of their own:
the FMU's variable table and a report read them without starting numba."""

from __future__ import annotations

import numpy as np

MODES = ("rbf_pd", "rbf_pd_composite", "pd", "computed_torque")
RBF_INPUTS = ("raw", "normalised")
TENSION_HANDLING = ("pseudo_inverse", "bounded")
N_NODES = 5
PAPER_KP = np.array([3000.0, 11000.0, 12000.0, 95.0, 80.0, 180.0])  # eq. (33)
PAPER_KD = np.array([150.0, 1900.0, 2100.0, 25.0, 22.0, 40.0])  # eq. (33)
