"""The MPC's actuator rows (leg lengths and speeds) linearised about the predicted plan.

The QP holds the legs in their strokes through the leg Jacobian, which changes with the pose.
Every step the rows' bounds follow the exact leg lengths at the poses the last plan predicts
(cheap: they are bounds); the rows' slopes, in ``A``, are refreshed only every
``constraints.relinearise_every`` steps, because a new ``A`` costs the solver a
refactorisation. The object counts ``A``'s versions so that each of the MPC's solvers (the
base QP's and the hold QP's share the rows) is given a new ``A`` once.
"""

from __future__ import annotations

import numpy as np

from ...platforms.base import Platform
from .qp import CondensedQP

__all__ = ["ActuatorRows"]


class ActuatorRows:
    """The actuator rows' bounds and slopes about the plan predicted from the current state.

    Parameters
    ----------
    qp : CondensedQP
        The base QP (its actuator rows; the hold QP has the same rows).
    platform : Platform
        The platform whose leg lengths and Jacobians the rows hold.
    A : ndarray, shape (m, n)
        The constraint matrix the solvers are given; its actuator rows are written in place.
    every : int
        Steps between new slopes (``constraints.relinearise_every``).
    """

    def __init__(self, qp: CondensedQP, platform: Platform, A: np.ndarray, every: int) -> None:
        self._qp, self._platform, self._A, self._every = qp, platform, A, int(every)
        dofs = qp.model.dofs
        self._dofs, self._nd = dofs, qp.model.nd
        self._all_dofs = bool(np.array_equal(dofs, np.arange(6)))
        # the fused kinematics pass of a platform that has one (lengths and Jacobians at once)
        self._lengths_and_jacobians = getattr(platform, "lengths_and_jacobians", None)
        self._vector_jac = True
        self.reset()

    def reset(self) -> None:
        """Start a run: new slopes at the next :meth:`update`, every solver up to date."""
        self._since = -1
        self._version = 0  # actuator-row slopes: the version each solver has
        self._seen = {"preview": 0, "hold": 0}

    def update(self, s0: np.ndarray, x: np.ndarray | None, l: np.ndarray,
               u: np.ndarray) -> bool:
        """Set the actuator rows' bounds (every step) and, every ``every`` steps, their
        slopes in ``A``, about the plan ``x`` predicts from ``s0``.

        Parameters
        ----------
        s0 : ndarray, shape (2 nd,)
            The DOF pose and velocity now (m, rad; m/s, rad/s).
        x : ndarray, shape (n,), or None
            The last accepted solution (None: the plan is to stay at ``s0``).
        l, u : ndarray, shape (m,)
            The rows' bounds, written in place at the actuator rows.

        Returns
        -------
        bool
            Whether ``A`` changed.
        """
        qp = self._qp
        nd = self._nd
        free = qp.free_response(s0)  # (the rows' bounds need it too)
        if x is not None:
            pd, px, vd = qp.predicted(s0, x, free)
        else:
            pd = px = np.repeat(s0[None, :nd], qp.points.size, axis=0)
            vd = np.repeat(s0[None, nd:], qp.points.size, axis=0)
        relin = self._since >= self._every or self._since < 0
        # the speed rows' Jacobians at the predicted poses every step (cheap, for the bounds);
        # the rows' slopes only every relinearise_every steps (a new A is a refactorisation)
        if self._all_dofs and self._lengths_and_jacobians is not None:
            # one pass over both sets of poses: the lengths at the look-ahead ones, the
            # Jacobians at both (those at the look-ahead poses serve a relinearisation)
            npt = pd.shape[0]
            ln, jj = self._lengths_and_jacobians(np.concatenate([pd, px]))
            lengths, jac_v = ln[:npt], jj[npt:]
            jac = jj[:npt] if relin else None
        else:
            full = np.zeros((pd.shape[0], 6))
            full[:, self._dofs] = pd
            lengths = np.atleast_2d(self._platform.inverse_kinematics(full))
            full_x = np.zeros((px.shape[0], 6))
            full_x[:, self._dofs] = px
            jac_v = self._jacobians(full_x)
            jac = self._jacobians(full) if relin else None
        if relin:
            self._since = 0
            self._version += 1
        self._since += 1
        qp.actuator_rows(s0, pd, lengths, jac, self._A if relin else None, l, u,
                         jac_speed=jac_v, v_bar=vd, free=free)
        return relin

    def new_matrix(self, solver: str) -> np.ndarray | None:
        """``A`` when the solver ``solver`` has not been given its current slopes, else None;
        after the call it counts as given.

        Parameters
        ----------
        solver : {"preview", "hold"}
            Which of the MPC's solvers.

        Returns
        -------
        ndarray, shape (m, n), or None
        """
        if self._seen[solver] == self._version:
            return None
        self._seen[solver] = self._version
        return self._A

    def _jacobians(self, poses: np.ndarray) -> np.ndarray:
        """Actuator Jacobians (n, na, nd) on the MPC's DOFs at full 6-vector ``poses``."""
        jac = self._platform.jacobian(poses) if self._vector_jac else None
        if jac is None or np.ndim(jac) != 3:
            jac = np.stack([self._platform.jacobian(p) for p in poses])
            self._vector_jac = False
        return jac[:, :, self._dofs]
