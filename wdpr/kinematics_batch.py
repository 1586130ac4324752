"""Kinematics of many samples at once, in numpy: a logged motion's wire speeds.

The same formulas as the compiled kernels of wdpr.attitude and wdpr.kinematics (tested equal to
them), written over arrays of samples. A report computes a whole log's in one call, and a
process that only reads a log (``wdpr-cosim report``) then does not start numba (0.4-0.7 s on
this machine) for it.
"""

from __future__ import annotations

import numpy as np


def rotation_matrices(phi: np.ndarray, theta: np.ndarray, psi: np.ndarray) -> np.ndarray:
    """R of :func:`wdpr.attitude.rotation_into` at n attitudes at once, shape (n, 3, 3)."""
    cf, sf = np.cos(phi), np.sin(phi)
    ct, st = np.cos(theta), np.sin(theta)
    cp, sp = np.cos(psi), np.sin(psi)
    R = np.empty((len(phi), 3, 3))
    R[:, 0, 0] = cp * ct
    R[:, 0, 1] = cp * st * sf - sp * cf
    R[:, 0, 2] = cp * st * cf + sp * sf
    R[:, 1, 0] = sp * ct
    R[:, 1, 1] = sp * st * sf + cp * cf
    R[:, 1, 2] = sp * st * cf - cp * sf
    R[:, 2, 0] = -st
    R[:, 2, 1] = ct * sf
    R[:, 2, 2] = ct * cf
    return R


def omegas_from_rates(theta: np.ndarray, psi: np.ndarray, rates: np.ndarray) -> np.ndarray:
    """omega = H(theta, psi) rates at n samples at once (rates (n, 3)), shape (n, 3): the
    formulas of wdpr.attitude's :func:`rate_to_omega` and :func:`omega_from_rates`."""
    ct, st = np.cos(theta), np.sin(theta)
    cp, sp = np.cos(psi), np.sin(psi)
    return np.column_stack(
        (
            cp * ct * rates[:, 0] - sp * rates[:, 1],
            sp * ct * rates[:, 0] + cp * rates[:, 1],
            -st * rates[:, 0] + rates[:, 2],
        )
    )


def wire_length_rates(
    B: np.ndarray, P: np.ndarray, poses: np.ndarray, pose_rates: np.ndarray
) -> np.ndarray:
    """L' = J(X) X' at each of n samples (poses, pose_rates: (n, 6)), shape (n, m): the wire
    speeds along a motion, as L_i' = -u_i . (v + omega x r_i) (wdpr.kinematics) over all
    samples at once: each sample's wdpr.kinematics.pose_jacobian(X) @ X' (tested). Written
    component by component over (n, m) arrays: 20,000 samples of 8 wires in 20 ms, against 42 ms
    through einsum and np.cross on (n, m, 3) arrays (2026-12-24)."""
    R = rotation_matrices(poses[:, 3], poses[:, 4], poses[:, 5])
    r = R @ P.T  # lever arms, world axes: (n, 3, m)
    rx, ry, rz = r[:, 0], r[:, 1], r[:, 2]
    wx = B[:, 0] - poses[:, 0, None] - rx
    wy = B[:, 1] - poses[:, 1, None] - ry
    wz = B[:, 2] - poses[:, 2, None] - rz
    ox, oy, oz = omegas_from_rates(poses[:, 4], poses[:, 5], pose_rates[:, 3:]).T[:, :, None]
    vx, vy, vz = pose_rates[:, 0, None], pose_rates[:, 1, None], pose_rates[:, 2, None]
    along = wx * (vx + oy * rz - oz * ry) + wy * (vy + oz * rx - ox * rz)
    along += wz * (vz + ox * ry - oy * rx)
    return -along / np.sqrt(wx * wx + wy * wy + wz * wz)
