"""The per-step evaluation of the MPC's condensed QP: the linear cost, the rows' bounds and
the actuator rows of a control step, and the predictions of a solution
(:class:`CondensedStep`, a base class of :class:`~mpc_cueing.cueing.mpc.qp.CondensedQP`,
whose assembly forms the matrices these read).
"""

from __future__ import annotations

import numpy as np

__all__ = ["CondensedStep"]


class CondensedStep:
    """The per-step methods of :class:`~mpc_cueing.cueing.mpc.qp.CondensedQP` (a base class
    of it: the attributes are the QP's, set by its assembly)."""

    def linear_cost(self, s0: np.ndarray, dz: np.ndarray, r: np.ndarray | None,
                    a_prev: np.ndarray, qr: np.ndarray | None = None) -> np.ndarray:
        """The linear cost ``q`` of a step.

        Parameters
        ----------
        s0 : ndarray, shape (2 nd,)
            The initial platform state: DOF positions (m, rad), then velocities.
        dz : ndarray, shape (nz,)
            The perception-state difference, simulator minus vehicle.
        r : ndarray, shape (H * 6,) or None
            The predicted reference deviation from rest over the horizon, row by row; not
            read when ``qr`` is given.
        a_prev : ndarray, shape (nd,)
            The achieved DOF acceleration (m/s^2, rad/s^2), for the jerk term.
        qr : ndarray, shape (nu,), optional
            ``Q_r r`` when the caller has it already (:meth:`reference_sums`).

        Returns
        -------
        ndarray, shape (n,)
        """
        q = np.zeros(self.n)
        if qr is None:
            qr = self.Q_r @ r
        q[:self.nu] = self.Q_s @ s0 + self.Q_z @ dz + qr + self.Q_a @ a_prev
        if self.fc is not None:
            q[self.nu:self.nu + self.n_fc] = self.fc.q
        return q

    def false_cue_bounds(self, s0: np.ndarray, z_sim: np.ndarray, z_veh: np.ndarray,
                         r: np.ndarray, l: np.ndarray, u: np.ndarray) -> None:
        """Set the false-cue hinge rows of ``l``, ``u`` in place (a no-op without the hinge).

        Parameters
        ----------
        s0 : ndarray, shape (2 nd,)
            The initial platform state (DOF positions, then velocities).
        z_sim, z_veh : ndarray, shape (nz,)
            The simulator's and the vehicle's perception states.
        r : ndarray, shape (H * 6,)
            The predicted reference deviation from rest over the horizon.
        l, u : ndarray, shape (m,)
            The rows' bounds, changed in place.
        """
        if self.fc is None:
            return
        hi, lo = self.fc.bounds(s0, z_sim, z_veh, r)
        u[self.groups["false_cue_hi"].start:self.groups["false_cue_hi"].stop] = hi
        l[self.groups["false_cue_lo"].start:self.groups["false_cue_lo"].stop] = lo

    def bounds(self, s0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The bounds of the fixed rows (the actuator rows are set by :meth:`actuator_rows`).

        Parameters
        ----------
        s0 : ndarray, shape (2 nd,)
            The initial platform state (DOF positions, then velocities).

        Returns
        -------
        (ndarray, ndarray)
            ``l, u``, shape (m,), in row units (the rows are scaled to their limits).
        """
        off = self.F @ s0
        return self.L0 - off, self.U0 - off

    def actuator_rows(self, s0: np.ndarray, p_bar: np.ndarray, lengths: np.ndarray,
                      jac: np.ndarray | None, A: np.ndarray | None, l: np.ndarray,
                      u: np.ndarray, jac_speed: np.ndarray | None = None,
                      v_bar: np.ndarray | None = None,
                      free: np.ndarray | None = None) -> None:
        """Fill the actuator rows of ``l``, ``u`` (and of ``A`` when ``jac`` is given) in place.

        Lengths: the leg lengths at the braking look-ahead poses of the constraint points are
        linearised about the predicted look-ahead poses ``p_bar`` (npt, nd): ``l(p) = lengths
        + J (p - p_bar)`` with the exact ``lengths`` (npt, na) there and the Jacobians ``J``
        (npt, na, nd). A new ``jac`` rewrites the rows of ``A`` (a refactorisation in OSQP);
        with ``jac=None`` the last Jacobians are kept and only the bounds move (the exact
        lengths at the new prediction with the previous slope).

        Speeds: ``J_v v`` at the points, with ``J_v`` the Jacobians at the predicted poses
        themselves (not the look-ahead ones: the safety layer checks the speed where the legs
        are). ``jac_speed`` (npt, na, nd) is given every step, with the predicted DOF
        velocities ``v_bar`` (npt, nd): when ``jac`` is given too it becomes the rows' slope;
        otherwise the kept slope ``J_v`` is corrected to be exact at the prediction, ``J_v v +
        (jac_speed - J_v) v_bar``, so a stale slope errs only by ``(jac_speed - J_v)(v -
        v_bar)``. Without ``jac_speed`` the length Jacobians serve for the speeds too.

        Parameters
        ----------
        s0 : ndarray, shape (2 nd,)
            The initial platform state (DOF positions, then velocities).
        p_bar : ndarray, shape (npt, nd)
            The predicted look-ahead poses the lengths are linearised about.
        lengths : ndarray, shape (npt, na)
            The exact leg lengths there, m.
        jac : ndarray, shape (npt, na, nd), or None
            The leg Jacobians there (None: keep the last slopes).
        A : ndarray, shape (m, n), or None
            The constraint matrix whose actuator rows are rewritten when ``jac`` is given.
        l, u : ndarray, shape (m,)
            The rows' bounds, changed in place.
        jac_speed : ndarray, shape (npt, na, nd), optional
            The leg Jacobians at the predicted poses, for the speed rows.
        v_bar : ndarray, shape (npt, nd), optional
            The predicted DOF velocities, with ``jac_speed``.
        free : ndarray, shape (3, npt, nd), optional
            :meth:`free_response` of ``s0``, when known.
        """
        if not self.na:
            return
        gl, gv = self.groups["actuator_length"], self.groups["actuator_speed"]
        if jac is not None:
            self._jac = jac.copy()
            self._jac_v = (jac if jac_speed is None else jac_speed).copy()
            assert A is not None
            Jl = jac / self.len_half[None, :, None]
            A[gl.start:gl.stop, :self.nu] = (Jl @ self._Gp_pts).reshape(-1, self.nu)
            Jv = self._jac_v / self.spd[None, :, None]
            A[gv.start:gv.stop, :self.nu] = (Jv @ self._Gv_pts).reshape(-1, self.nu)
        J = self._jac
        if free is None:
            free = self.free_response(s0)
        pp, vv = free[0], free[2]
        # (stacked products as matmul: einsum's parsing costs more than these small products)
        base = lengths + (J @ (pp - p_bar)[:, :, None])[:, :, 0]
        l[gl.start:gl.stop] = ((self.len_lo - base) / self.len_half).ravel()
        u[gl.start:gl.stop] = ((self.len_hi - base) / self.len_half).ravel()
        Jv = self._jac_v
        speed = (Jv @ vv[:, :, None])[:, :, 0]
        if jac_speed is not None and v_bar is not None:  # (a zero correction on a new slope)
            speed = speed + ((jac_speed - Jv) @ v_bar[:, :, None])[:, :, 0]
        sv = (speed / self.spd).ravel()
        l[gv.start:gv.stop] = -1.0 - sv
        u[gv.start:gv.stop] = 1.0 - sv

    def free_response(self, s0: np.ndarray) -> np.ndarray:
        """The three predictions of :meth:`predicted` without input: the look-ahead poses,
        the poses and the velocities at the constraint points that ``s0`` alone leads to.

        Parameters
        ----------
        s0 : ndarray, shape (2 nd,)
            The initial platform state (DOF positions, then velocities).

        Returns
        -------
        ndarray, shape (3, npt, nd)
            SI.
        """
        return (self._Phi_pred @ s0).reshape(3, self.points.size, self.nd)

    def predicted(self, s0: np.ndarray, x: np.ndarray, free: np.ndarray | None = None
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`predicted_poses`, :meth:`predicted_positions` and
        :meth:`predicted_velocities` of a solution, in one product.

        Parameters
        ----------
        s0 : ndarray, shape (2 nd,)
            The initial platform state (DOF positions, then velocities).
        x : ndarray, shape (n,)
            A solution of the QP.
        free : ndarray, shape (3, npt, nd), optional
            :meth:`free_response` of ``s0``, when known.

        Returns
        -------
        (ndarray, ndarray, ndarray)
            Each (npt, nd), SI.
        """
        if free is None:
            free = self.free_response(s0)
        pd, px, vd = free + (self._G_pred @ x[:self.nu]).reshape(free.shape)
        return pd, px, vd

    def predicted_positions(self, s0: np.ndarray, x: np.ndarray) -> np.ndarray:
        """DOF poses at the constraint points (without the braking look-ahead of
        :meth:`predicted_poses`).

        Parameters
        ----------
        s0 : ndarray, shape (2 nd,)
            The initial platform state.
        x : ndarray, shape (n,)
            A solution of the QP.

        Returns
        -------
        ndarray, shape (npt, nd)
        """
        return self.predicted(s0, x)[1]

    def predicted_velocities(self, s0: np.ndarray, x: np.ndarray) -> np.ndarray:
        """DOF velocities at the constraint points.

        Parameters
        ----------
        s0 : ndarray, shape (2 nd,)
            The initial platform state.
        x : ndarray, shape (n,)
            A solution of the QP.

        Returns
        -------
        ndarray, shape (npt, nd)
        """
        return self.predicted(s0, x)[2]

    def predicted_poses(self, s0: np.ndarray, x: np.ndarray) -> np.ndarray:
        """DOF poses at the constraint points at the braking look-ahead (the leg-length rows'
        poses).

        Parameters
        ----------
        s0 : ndarray, shape (2 nd,)
            The initial platform state.
        x : ndarray, shape (n,)
            A solution of the QP.

        Returns
        -------
        ndarray, shape (npt, nd)
        """
        return self.predicted(s0, x)[0]

    def accelerations(self, x: np.ndarray) -> np.ndarray:
        """The block accelerations of a solution.

        Parameters
        ----------
        x : ndarray, shape (n,)
            A solution of the QP.

        Returns
        -------
        ndarray, shape (nb, nd)
            m/s^2, rad/s^2.
        """
        return (x[:self.nu] * self.sa).reshape(self.nb, self.nd)
