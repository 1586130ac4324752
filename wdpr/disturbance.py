"""The external disturbance of eq. (34)-(35).

    delta_i = d1 + d2 |e| + d3 |e'|,  i = 1..6,  d = (1, 2, 3)       (eq. 34)
    delta   = [delta_1, delta_2, delta_3 + m g, delta_4, delta_5, delta_6]   (eq. 35)

|e| and |e'| are Euclidean norms of the 6-vectors (m and rad mixed, as printed). Applied as a
wrench on the end effector (N on the first three axes, N.m on the last three, world axes).

The "+ m g" of eq. (35) is the paper's own gravity term in its sign convention (ERRATA.md); our
plant already has real gravity along -z, so it is left out unless ``include_weight`` is set.
"""

from __future__ import annotations

import numpy as np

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
    d1, d2, d3 = coefficients
    delta = np.full(6, d1 + d2 * float(np.linalg.norm(e)) + d3 * float(np.linalg.norm(de)))
    if include_weight:
        delta[2] += mass_kg * gravity_m_per_s2
    return delta
