"""Attitude convention: roll-pitch-yaw (phi, theta, psi), as in the paper.

The rotation from body to world axes is ``R = Rz(psi) Ry(theta) Rx(phi)`` (z-y-x Euler angles,
body x forward, world z up). The world-frame angular velocity omega relates to the attitude
rates by ``omega = H(theta, psi) [phi', theta', psi']^T`` with

    H = [[cos psi cos theta, -sin psi, 0],
         [sin psi cos theta,  cos psi, 0],
         [-sin theta,         0,       1]],     det H = cos theta,

singular at theta = +/-90 deg (the trajectories here stay within +/-30 deg). The pose-rate map
of the paper is ``G = blockdiag(I3, H)``: twist [v; omega] = G X'.
"""

from __future__ import annotations

import math

import numpy as np

from wdpr.jit import inline_kernel, kernel


@kernel
def rotation_matrix(phi: float, theta: float, psi: float) -> np.ndarray:
    """R = Rz(psi) Ry(theta) Rx(phi), body to world, shape (3, 3)."""
    R = np.empty((3, 3))
    rotation_into(phi, theta, psi, R)
    return R


@inline_kernel
def rotation_into(phi: float, theta: float, psi: float, R: np.ndarray) -> None:
    """Write R = Rz(psi) Ry(theta) Rx(phi) into the (3, 3) array ``R`` (no allocation)."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    R[0, 0] = cp * ct
    R[0, 1] = cp * st * sf - sp * cf
    R[0, 2] = cp * st * cf + sp * sf
    R[1, 0] = sp * ct
    R[1, 1] = sp * st * sf + cp * cf
    R[1, 2] = sp * st * cf - cp * sf
    R[2, 0] = -st
    R[2, 1] = ct * sf
    R[2, 2] = ct * cf


@kernel
def rate_to_omega(theta: float, psi: float) -> np.ndarray:
    """H(theta, psi): world angular velocity from roll-pitch-yaw rates, shape (3, 3)."""
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    H = np.zeros((3, 3))
    H[0, 0] = cp * ct
    H[0, 1] = -sp
    H[1, 0] = sp * ct
    H[1, 1] = cp
    H[2, 0] = -st
    H[2, 2] = 1.0
    return H


@inline_kernel
def omega_from_rates(H: np.ndarray, rates: np.ndarray) -> tuple[float, float, float]:
    """omega = H rates as three floats, for ``H`` from :func:`rate_to_omega` (its zeros, and
    H[2, 2] = 1, left out) and the roll-pitch-yaw ``rates`` (3,)."""
    return (
        H[0, 0] * rates[0] + H[0, 1] * rates[1],
        H[1, 0] * rates[0] + H[1, 1] * rates[1],
        H[2, 0] * rates[0] + rates[2],
    )


@kernel
def rate_to_omega_dot(theta: float, psi: float, dtheta: float, dpsi: float) -> np.ndarray:
    """H' = dH/dt for attitude rates (dtheta, dpsi), shape (3, 3)."""
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    Hd = np.zeros((3, 3))
    Hd[0, 0] = -sp * dpsi * ct - cp * st * dtheta
    Hd[0, 1] = -cp * dpsi
    Hd[1, 0] = cp * dpsi * ct - sp * st * dtheta
    Hd[1, 1] = -sp * dpsi
    Hd[2, 0] = -ct * dtheta
    return Hd


@inline_kernel
def omega_to_rate(theta: float, psi: float, omega: np.ndarray, out: np.ndarray) -> None:
    """Write H^-1 omega, the roll-pitch-yaw rates, into ``out`` (3,)."""
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    dphi = (cp * omega[0] + sp * omega[1]) / ct
    out[0] = dphi
    out[1] = -sp * omega[0] + cp * omega[1]
    out[2] = omega[2] + st * dphi


@kernel
def pose_rate_map(pose: np.ndarray) -> np.ndarray:
    """G(X) = blockdiag(I3, H): twist [v; omega] = G X', shape (6, 6)."""
    G = np.zeros((6, 6))
    G[0, 0] = G[1, 1] = G[2, 2] = 1.0
    G[3:, 3:] = rate_to_omega(pose[4], pose[5])
    return G
