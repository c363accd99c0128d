"""The motion an occupant senses at the head, as the MPC's model has it: the exact (nonlinear)
rigid-body expression in CasADi (:func:`sensed_motion_expression`) and the same expression in
plain floats for one state (:func:`sensed_deviation`), what a control step feeds back.

``CONVENTIONS.md``: ``f = R^T (a + (0, 0, g)) + alpha x r + omega x (omega x r)``,
``omega = E(euler) d(euler)``, as a deviation from rest ``(f - (0, 0, g), omega)``.
"""

from __future__ import annotations

import math
from typing import Any

import casadi as ca
import numpy as np

from ...constants import G

__all__ = ["sensed_motion_expression", "sensed_deviation"]


def _rot(phi: Any, theta: Any, psi: Any) -> Any:
    """``R_world_from_body = Rz(psi) Ry(theta) Rx(phi)`` as a CasADi SX matrix."""
    cf, sf = ca.cos(phi), ca.sin(phi)
    ct, st = ca.cos(theta), ca.sin(theta)
    cp, sp = ca.cos(psi), ca.sin(psi)
    rx = ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, cf, -sf), ca.horzcat(0, sf, cf))
    ry = ca.vertcat(ca.horzcat(ct, 0, st), ca.horzcat(0, 1, 0), ca.horzcat(-st, 0, ct))
    rz = ca.vertcat(ca.horzcat(cp, -sp, 0), ca.horzcat(sp, cp, 0), ca.horzcat(0, 0, 1))
    return ca.mtimes([rz, ry, rx])


def sensed_motion_expression(head: np.ndarray) -> tuple[Any, Any, Any, Any]:
    """The exact motion sensed at the head as CasADi SX expressions.

    Parameters
    ----------
    head : ndarray, shape (3,)
        Head position in the platform frame, m.

    Returns
    -------
    pose, velocity, acceleration : casadi.SX, shape (6, 1)
        Symbols: pose relative to neutral (x, y, z m; roll, pitch, yaw rad) and its first and
        second time derivatives (Euler-angle rates).
    deviation : casadi.SX, shape (6, 1)
        ``(f - (0, 0, g), omega)`` in the body frame at the head, m/s^2 and rad/s.
    """
    p = ca.SX.sym("pose", 6)
    v = ca.SX.sym("velocity", 6)
    a = ca.SX.sym("acceleration", 6)
    phi, theta = p[3], p[4]
    e_rate = ca.vertcat(
        ca.horzcat(1, 0, -ca.sin(theta)),
        ca.horzcat(0, ca.cos(phi), ca.sin(phi) * ca.cos(theta)),
        ca.horzcat(0, -ca.sin(phi), ca.cos(phi) * ca.cos(theta)))
    omega = ca.mtimes(e_rate, v[3:])
    # body angular acceleration: d/dt (E(euler) euler_rate)
    alpha = ca.mtimes(ca.jacobian(omega, p[3:]), v[3:]) + ca.mtimes(e_rate, a[3:])
    r = ca.DM(np.asarray(head, dtype=float).reshape(3))
    rot = _rot(p[3], p[4], p[5])
    f = (ca.mtimes(rot.T, a[:3] + ca.DM([0.0, 0.0, G])) + ca.cross(alpha, r)
         + ca.cross(omega, ca.cross(omega, r)))
    dev = ca.vertcat(f - ca.DM([0.0, 0.0, G]), omega)
    return p, v, a, dev


def sensed_deviation(pose: np.ndarray, velocity: np.ndarray, acceleration: np.ndarray,
                     head: np.ndarray) -> np.ndarray:
    """The exact sensed deviation ``(f - (0, 0, g), omega)`` (6,) of one platform state, the
    expression of :func:`sensed_motion_expression` evaluated in plain floats.

    The controller evaluates it once per step; a call of the compiled CasADi function costs
    several times more in argument conversion than the arithmetic itself.

    Parameters
    ----------
    pose, velocity, acceleration : ndarray, shape (6,)
        Pose relative to neutral (x, y, z m; roll, pitch, yaw rad) and its first and second
        time derivatives (Euler-angle rates).
    head : ndarray, shape (3,)
        Head position in the platform frame, m.

    Returns
    -------
    ndarray, shape (6,)
        Body-frame specific-force deviation (m/s^2) and angular velocity (rad/s) at the head.
    """
    _, _, _, phi, theta, psi = pose.tolist()
    d_phi, d_theta, d_psi = velocity[3:].tolist()
    ax, ay, az, dd_phi, dd_theta, dd_psi = acceleration.tolist()
    rx, ry, rz = head.tolist()
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    # omega = E(euler) d(euler); alpha = d/dt omega (CONVENTIONS.md)
    wx = d_phi - st * d_psi
    wy = cf * d_theta + sf * ct * d_psi
    wz = -sf * d_theta + cf * ct * d_psi
    alx = -ct * d_psi * d_theta + dd_phi - st * dd_psi
    aly = ((-sf * d_theta + cf * ct * d_psi) * d_phi - sf * st * d_psi * d_theta
           + cf * dd_theta + sf * ct * dd_psi)
    alz = ((-cf * d_theta - sf * ct * d_psi) * d_phi - cf * st * d_psi * d_theta
           - sf * dd_theta + cf * ct * dd_psi)
    # R^T (a + g e_z) with R = Rz(psi) Ry(theta) Rx(phi)
    bz = az + G
    fx = cp * ct * ax + sp * ct * ay - st * bz
    fy = ((cp * st * sf - sp * cf) * ax + (sp * st * sf + cp * cf) * ay + ct * sf * bz)
    fz = ((cp * st * cf + sp * sf) * ax + (sp * st * cf - cp * sf) * ay + ct * cf * bz)
    # alpha x r + omega x (omega x r)
    cx, cy, cz = wy * rz - wz * ry, wz * rx - wx * rz, wx * ry - wy * rx
    fx += aly * rz - alz * ry + wy * cz - wz * cy
    fy += alz * rx - alx * rz + wz * cx - wx * cz
    fz += alx * ry - aly * rx + wx * cy - wy * cx
    return np.array([fx, fy, fz - G, wx, wy, wz])
