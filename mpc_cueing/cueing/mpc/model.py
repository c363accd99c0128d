"""The MPC's prediction model, built symbolically in CasADi from the platform and the perception
model, and its lifted (condensed) form over a move-blocked horizon.

The chain, per control step ``dt`` (the harness's sample time)
--------------------------------------------------------------
1. Platform DOF kinematics: for each DOF ``j`` the platform has, position ``p_j`` (m or rad,
   relative to neutral) and velocity ``v_j`` (m/s or Euler-angle rate, rad/s); the input is the
   DOF acceleration ``a_j`` (m/s^2 or rad/s^2), held constant over a step (exact ZOH of the
   double integrator: ``p+ = p + v dt + a dt^2 / 2``, ``v+ = v + a dt``).
2. Motion sensed at the head, as a CasADi expression of the *nonlinear* rigid-body kinematics
   (``CONVENTIONS.md``: ``f = R^T (a + (0, 0, g)) + alpha x r + omega x (omega x r)``,
   ``omega = E(euler) d(euler)``), as a deviation from rest ``(f - (0, 0, g), omega)``; the MPC
   uses its Jacobian about neutral at rest: the gravity tilt coupling ``g (-theta, phi)``, the
   ``alpha x r`` term of the head offset, and ``omega = d(euler)``. The nonlinear expression is
   kept as a compiled ``casadi.Function``. On a platform that yaws, with world-frame
   translations, the Jacobian about rest at a yaw ``psi0`` differs from the one at neutral by a
   rotation of the translational acceleration into the yawed body frame (``f_xy = Rz(psi0)^T
   a_xy``): at ``psi0 = 90 deg`` a world-x acceleration is felt as ``f_y``. The model keeps the
   exact decomposition ``Cs(psi0) = Cs0 + cos(psi0) Csc + sin(psi0) Css`` (the same for
   ``Ds``), read from the CasADi Jacobian at three yaws and checked at two more, so the
   controller can relinearise about the current yaw without CasADi in the loop.
3. The vestibular model (``PerceptionModel.casadi_model``; none for
   :class:`~mpc_cueing.perception.IdentityPerception`) fed the sensed deviation sampled at the
   step instants, exactly as the harness evaluates it (:meth:`VestibularModel.perceive_array`:
   ``z[k+1] = Ad z[k] + Bd u[k]``, ``y[k] = Cd z[k] + Dd u[k]``): the perception model's
   discrete form, the continuous model's response to the samples interpolated by its hold
   (cubic by default; :func:`mpc_cueing.perception.statespace.hold_equivalent`), whose
   ``Dd`` carries the hold's feed-through of the current sample and whose states include the
   earlier samples the hold needs. Taken as built, so the prediction and the harness's
   perception cannot drift apart.

Timing, matching the harness: at control step ``k`` the algorithm picks ``a_k``; the platform
reaches ``s_k = (p_k, v_k)`` at the step's instant and the simulator's sensed motion there is
``u_k = Cs s_k + Ds a_k``. The combined state of the prediction is ``xi_k = (s_{k-1}, z_k)``.

Lifting: over a horizon of ``H`` samples, the input is move-blocked (block ``b`` holds one
acceleration per DOF over ``blocks[b]`` consecutive samples), and everything the QP needs is an
affine map of the block inputs ``U`` (shape ``nb * nd``, block-major) and of the initial
conditions; see :class:`LiftedModel`.

The sensed motion's expressions are in :mod:`~mpc_cueing.cueing.mpc.sensed`, the lifting and
the move blocking in :mod:`~mpc_cueing.cueing.mpc.lifted`; their names are re-exported here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
from scipy.linalg import expm

from ...constants import CHANNELS
from ...perception.base import PerceptionModel
from ...platforms.base import Platform
from .lifted import LiftedModel, at_yaw, make_blocks
from .sensed import _rot, sensed_deviation, sensed_motion_expression  # noqa: F401 (_rot: the C export)

__all__ = ["PredictionModel", "LiftedModel", "sensed_motion_expression", "sensed_deviation",
           "make_blocks", "at_yaw"]


@dataclass(frozen=True, eq=False)
class PredictionModel:
    """The discrete prediction model at the control step, from CasADi.

    Attributes
    ----------
    dofs : ndarray of int, shape (nd,)
        Indices into the 6-vector pose of the DOFs the platform has.
    dt : float
        Control step, s.
    As, Bs : ndarray, shapes (2 nd, 2 nd), (2 nd, nd)
        Platform step ``s_k = As s_{k-1} + Bs a_k``, ``s = (p, v)``.
    Cs, Ds : ndarray, shapes (6, 2 nd), (6, nd)
        Linearised sensed deviation ``u_k = Cs s_k + Ds a_k`` (six channels).
    Az, Bz, Cz, Dz : ndarray
        Discrete vestibular model (``nz`` states, the perception model's
        ``state_space("discrete", dt)``) on the perceived channels: ``z+ = Az z + Bz u``,
        ``y = Cz z + Dz u`` with ``u`` the six channels and ``y`` the six channels (channels
        the model lacks are passed through: perceived = physical).
    channel_index : ndarray of int
        The channels the perception model has.
    sensed : casadi.Function
        The exact nonlinear ``(pose, velocity, acceleration) -> deviation`` (6-vectors), with
        world-frame translations (``CONVENTIONS.md``).
    step : casadi.Function
        The fine step ``(s_prev, z, a) -> (s, z_next, y)`` of the linear model (for tests).
    yaw_parts : tuple of ndarray or None
        ``(Cs0, Csc, Css, Ds0, Dsc, Dss)``: the yaw dependence of ``(Cs, Ds)`` (see
        :meth:`linearisation`); None when the linearisation does not depend on the yaw (no yaw
        DOF, or translations that turn with the yaw, ``Platform.translations_follow_yaw``).
    """

    dofs: np.ndarray
    dt: float
    As: np.ndarray
    Bs: np.ndarray
    Cs: np.ndarray
    Ds: np.ndarray
    Az: np.ndarray
    Bz: np.ndarray
    Cz: np.ndarray
    Dz: np.ndarray
    channel_index: np.ndarray
    sensed: Any
    step: Any
    yaw_parts: tuple[np.ndarray, ...] | None = None

    @property
    def yaw_dependent(self) -> bool:
        """Whether :meth:`linearisation` depends on the yaw."""
        return self.yaw_parts is not None

    def linearisation(self, yaw: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """``(Cs, Ds)`` of the sensed deviation linearised about rest at a platform yaw.

        Parameters
        ----------
        yaw : float
            Platform yaw, rad; at 0 the result is the model's ``Cs``, ``Ds``.

        Returns
        -------
        Cs : ndarray, shape (6, 2 nd)
            Sensed deviation per DOF position and velocity.
        Ds : ndarray, shape (6, nd)
            Sensed deviation per DOF acceleration.
        """
        if self.yaw_parts is None:
            return self.Cs, self.Ds
        C0, Cc, Csn, D0, Dc, Dsn = self.yaw_parts
        Cs, Ds = at_yaw(((C0, D0), (Cc, Dc), (Csn, Dsn)), yaw)
        return Cs, Ds

    @property
    def nd(self) -> int:
        """Number of platform DOFs (inputs)."""
        return int(self.dofs.size)

    @property
    def nz(self) -> int:
        """Number of perception states."""
        return int(self.Az.shape[0])

    @classmethod
    def build(cls, platform: Platform, perception: PerceptionModel, dt: float) -> PredictionModel:
        """Build the model for ``platform`` (its DOFs and head position) and ``perception``.

        Parameters
        ----------
        platform : Platform
        perception : PerceptionModel
            A model with ``casadi_model(kind, dt)`` (the vestibular models), or one without
            dynamics (identity: perceived = physical deviation).
        dt : float
            Control step, s.
        """
        dofs = np.asarray(platform.dof_index, dtype=int)
        nd = dofs.size
        p, v, a, dev = sensed_motion_expression(platform.head_position)
        sensed = ca.Function("sensed", [p, v, a], [dev], ["pose", "velocity", "acceleration"],
                             ["deviation"])
        # platform DOF kinematics, continuous, in CasADi; exact ZOH by the matrix exponential
        sp = ca.SX.sym("p", nd)
        sv = ca.SX.sym("v", nd)
        sa = ca.SX.sym("a", nd)
        s = ca.vertcat(sp, sv)
        sdot = ca.vertcat(sv, sa)
        Ac = np.array(ca.DM(ca.evalf(ca.jacobian(sdot, s))))
        Bc = np.array(ca.DM(ca.evalf(ca.jacobian(sdot, sa))))
        As, Bs = _zoh(Ac, Bc, dt)
        # sensed deviation as a function of the DOF state, linearised about neutral at rest
        full_p = ca.SX.zeros(6)
        full_v = ca.SX.zeros(6)
        full_a = ca.SX.zeros(6)
        for i, j in enumerate(dofs):
            full_p[int(j)] = sp[i]
            full_v[int(j)] = sv[i]
            full_a[int(j)] = sa[i]
        dev_s = sensed(full_p, full_v, full_a)
        jac = ca.Function("sensed_linear", [sp, sv, sa],
                          [ca.jacobian(dev_s, s), ca.jacobian(dev_s, sa)])
        Cs_dm, Ds_dm = jac(np.zeros(nd), np.zeros(nd), np.zeros(nd))
        Cs, Ds = np.array(Cs_dm), np.array(Ds_dm)
        yaw_parts = None
        if 5 in dofs and not getattr(platform, "translations_follow_yaw", False):
            yaw_parts = _yaw_decomposition(jac, nd, int(np.flatnonzero(dofs == 5)[0]))
        # perception
        chan_names = tuple(getattr(perception, "channel_names", CHANNELS))
        cidx = np.array([CHANNELS.index(c) for c in chan_names], dtype=int)
        if hasattr(perception, "casadi_model"):
            cm = perception.casadi_model("discrete", dt)
            nz = int(cm.x.shape[0])
            zs = ca.SX.sym("z", nz)
            us = ca.SX.sym("u", 6)
            zn, y_sub = cm.function(zs, us[cidx.tolist()])
            y = ca.SX(us)  # channels the model lacks: perceived = physical
            for i, c in enumerate(cidx):
                y[int(c)] = y_sub[i]
            pf = ca.Function("perc", [zs, us], [ca.jacobian(zn, zs), ca.jacobian(zn, us),
                                                ca.jacobian(y, zs), ca.jacobian(y, us)])
            Az, Bz, Cz, Dz = (np.array(m) for m in pf(np.zeros(nz), np.zeros(6)))
        else:
            nz = 0
            Az, Bz, Cz, Dz = np.zeros((0, 0)), np.zeros((0, 6)), np.zeros((6, 0)), np.eye(6)
            cidx = np.arange(6)
        # the fine step of the linear model, in CasADi (documentation and tests)
        sprev = ca.SX.sym("s_prev", 2 * nd)
        z = ca.SX.sym("z", nz)
        s_new = ca.mtimes(ca.DM(As), sprev) + ca.mtimes(ca.DM(Bs), sa)
        u_new = ca.mtimes(ca.DM(Cs), s_new) + ca.mtimes(ca.DM(Ds), sa)
        z_next = ca.mtimes(ca.DM(Az), z) + ca.mtimes(ca.DM(Bz), u_new)
        y_new = ca.mtimes(ca.DM(Cz), z) + ca.mtimes(ca.DM(Dz), u_new)
        step = ca.Function("mpc_step", [sprev, z, sa], [s_new, z_next, y_new],
                           ["s_prev", "z", "a"], ["s", "z_next", "y"])
        return cls(dofs, float(dt), As, Bs, Cs, Ds, Az, Bz, Cz, Dz, cidx, sensed, step,
                   yaw_parts)

    def steady_state(self, u: np.ndarray) -> np.ndarray:
        """Perception state in equilibrium with a constant sensed deviation.

        Parameters
        ----------
        u : ndarray, shape (6,)
            Sensed deviation from rest ``(f - (0, 0, g), omega)``, m/s^2 and rad/s, head frame.

        Returns
        -------
        ndarray, shape (nz,)
        """
        if self.nz == 0:
            return np.zeros(0)
        n = self.nz
        return np.linalg.solve(np.eye(n) - self.Az, self.Bz @ np.asarray(u, float))

    def sensed_exact(self, pose: np.ndarray, velocity: np.ndarray,
                     acceleration: np.ndarray) -> np.ndarray:
        """Exact (nonlinear) sensed deviation of a platform state.

        Parameters
        ----------
        pose, velocity, acceleration : ndarray, shape (6,)
            Pose ``(x, y, z, roll, pitch, yaw)`` relative to neutral (m, rad), its rates and
            second derivatives (Euler-angle rates).

        Returns
        -------
        ndarray, shape (6,)
            ``(f - (0, 0, g), omega)`` at the head, m/s^2 and rad/s, head frame.
        """
        return np.array(self.sensed(pose, velocity, acceleration)).reshape(6)


def _yaw_decomposition(jac: Any, nd: int, iyaw: int) -> tuple[np.ndarray, ...] | None:
    """``(Cs0, Csc, Css, Ds0, Dsc, Dss)`` with ``M(psi) = M0 + cos(psi) Mc + sin(psi) Ms`` for
    the Jacobians ``M = (Cs, Ds)`` about rest at yaw ``psi``, or None when they do not depend
    on the yaw. Read at yaw 0, pi/2 and pi; verified at two other yaws (a model whose yaw
    dependence is not of this form raises, rather than being relinearised wrongly)."""
    def at(psi: float) -> tuple[np.ndarray, np.ndarray]:
        p = np.zeros(nd)
        p[iyaw] = psi
        C, D = jac(p, np.zeros(nd), np.zeros(nd))
        return np.array(C), np.array(D)

    (C_0, D_0), (C_h, D_h), (C_p, D_p) = at(0.0), at(0.5 * math.pi), at(math.pi)
    parts = []
    for m0, mh, mp in ((C_0, C_h, C_p), (D_0, D_h, D_p)):
        base = 0.5 * (m0 + mp)
        parts += [base, 0.5 * (m0 - mp), mh - base]
    if all(np.allclose(x, 0.0, atol=1e-12) for x in (parts[1], parts[2], parts[4], parts[5])):
        return None
    for psi in (0.7, -2.1):
        C, D = at(psi)
        c, s = math.cos(psi), math.sin(psi)
        err = max(np.abs(parts[0] + c * parts[1] + s * parts[2] - C).max(),
                  np.abs(parts[3] + c * parts[4] + s * parts[5] - D).max())
        if err > 1e-9:
            raise RuntimeError(f"the sensed-motion Jacobian's yaw dependence is not of the form "
                               f"M0 + cos(psi) Mc + sin(psi) Ms (error {err:.3g})")
    return tuple(parts)


def _zoh(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation by one matrix exponential."""
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A * dt
    M[:n, n:] = B * dt
    E = expm(M)
    return E[:n, :n], E[:n, n:]
