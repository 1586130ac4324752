"""The external disturbance of eq. (34)-(35).

    delta_i = d1 + d2 |e| + d3 |e'|,  i = 1..6,  d = (1, 2, 3)       (eq. 34)
    delta   = [delta_1, delta_2, delta_3 + m g, delta_4, delta_5, delta_6]   (eq. 35)

|e| and |e'| are Euclidean norms of the 6-vectors (m and rad mixed, as printed). Applied as a
wrench on the end effector (N on the first three axes, N.m on the last three, world axes).

The "+ m g" of eq. (35) is the paper's own gravity term in its sign convention (ERRATA.md); our
plant already has real gravity along -z, so it is left out unless ``include_weight`` is set.

Units. The paper adds delta_i to every axis with no unit: read literally, 1 N on the force axes
and 1 N.m on the moment axes. Readings differ on both (docs/reproduction.md, the reading study),
so each axis has its own scale: ``scales`` (6,) multiplies delta axis by axis.
"""

from __future__ import annotations

import math

import numpy as np

from wdpr.jit import kernel

PAPER_COEFFICIENTS = (1.0, 2.0, 3.0)


def paper_disturbance(
    e: np.ndarray,
    de: np.ndarray,
    mass_kg: float,
    gravity_m_per_s2: float,
    coefficients: tuple[float, float, float] = PAPER_COEFFICIENTS,
    include_weight: bool = False,
) -> np.ndarray:
    """delta (6,) for pose error e (6,) and its rate de (6,)."""
    delta = np.empty(6)
    d1, d2, d3 = (float(c) for c in coefficients)
    weight_N = mass_kg * gravity_m_per_s2 if include_weight else 0.0
    disturbance_into(
        np.zeros(6),
        np.zeros(6),
        np.asarray(e, dtype=np.float64),
        np.asarray(de, dtype=np.float64),
        d1,
        d2,
        d3,
        weight_N,
        np.ones(6),
        delta,
    )
    return delta


@kernel
def disturbance_into(
    Xd: np.ndarray,
    dXd: np.ndarray,
    X: np.ndarray,
    dX: np.ndarray,
    d1: float,
    d2: float,
    d3: float,
    weight_N: float,
    scales: np.ndarray,
    out: np.ndarray,
) -> None:
    """out (6,) = scales * delta for e = X - Xd, e' = X' - Xd' (eq. 34-35), axis by axis; weight_N
    is added to the third axis (the + m g of eq. 35; 0 when the plant has its own gravity)."""
    ne, nde = 0.0, 0.0
    for k in range(X.shape[0]):
        ne += (X[k] - Xd[k]) ** 2
        nde += (dX[k] - dXd[k]) ** 2
    level = d1 + d2 * math.sqrt(ne) + d3 * math.sqrt(nde)
    for k in range(out.shape[0]):
        out[k] = scales[k] * level
    out[2] += scales[2] * weight_N
