"""Many filter blocks stepped together (:class:`FilterBank`: one block-diagonal update, which
keeps a washout step to a few microseconds), and the consistent path through a commanded
motion (:class:`PathFollower`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..platforms.safety import integrate, tracking_acceleration
from .statespace_filter import StateSpaceFilter


class FilterBank:
    """Several blocks stepped together: one block-diagonal update per step.

    Block ``i`` is fed input ``u[i]``; :meth:`step` returns every block's outputs
    concatenated, and :attr:`slices` says where each block's outputs are.

    Parameters
    ----------
    filters : sequence of StateSpaceFilter
        All at the same ``dt``.

    Raises
    ------
    ValueError
        If there is no filter, or they are at different ``dt``.
    """

    def __init__(self, filters: Sequence[StateSpaceFilter]) -> None:
        self.filters = list(filters)
        if not self.filters:
            raise ValueError("FilterBank: no filters")
        dts = {f.dt for f in self.filters}
        if len(dts) != 1:
            raise ValueError(f"FilterBank: filters at different dt {sorted(dts)}")
        n = sum(f.n_states for f in self.filters)
        m = sum(len(f.outputs) for f in self.filters)
        nu = len(self.filters)
        self.ad = np.zeros((n, n))
        self.bd = np.zeros((n, nu))
        self.cad = np.zeros((m, n))
        self.dd = np.zeros((m, nu))
        self.slices: list[slice] = []
        self._state_slices: list[slice] = []
        i = j = 0
        for col, f in enumerate(self.filters):
            ns, no = f.n_states, len(f.outputs)
            self.ad[i:i + ns, i:i + ns] = f.ad
            self.bd[i:i + ns, col] = f.bd
            self.cad[j:j + no, i:i + ns] = f.cad
            self.dd[j:j + no, col] = f.dd
            self._state_slices.append(slice(i, i + ns))
            self.slices.append(slice(j, j + no))
            i += ns
            j += no
        self.x = np.zeros(n)

    def reset(self, u0: Sequence[float]) -> None:
        """Put every block in trim for its constant input.

        Parameters
        ----------
        u0 : sequence of float
            One input per block, in block order.
        """
        for f, s, u in zip(self.filters, self._state_slices, u0, strict=True):
            self.x[s] = f.steady_state(float(u))

    def step(self, u: np.ndarray) -> np.ndarray:
        """Advance every block one step.

        Parameters
        ----------
        u : ndarray, shape (n_blocks,)
            One input per block, held over the step.

        Returns
        -------
        ndarray
            Every block's outputs at the end of the step, concatenated (see
            :attr:`slices`).
        """
        y = self.cad @ self.x + self.dd @ u
        self.x = self.ad @ self.x + self.bd @ u
        return y


class PathFollower:
    """A consistent path through a sampled pose signal: one constant acceleration per step,
    integrated exactly, that follows the signal.

    An algorithm whose pose is a static map of its (noisy, sampled) input has no derivatives
    of its own: backward differences of such a pose are not the motion of any platform (its
    velocity jumps at every sample). This follower is what a platform can perform instead:
    per step the acceleration is the signal's own change of chord velocity (feed-forward)
    plus a critically damped correction of the pose and velocity it would miss at the end
    of the step (:func:`mpc_cueing.platforms.safety.tracking_acceleration`), and pose,
    velocity and acceleration are then one trajectory. A signal that is itself consistent is
    reproduced.

    Parameters
    ----------
    n : int
        Number of coordinates.
    dt : float
        Control step, s.
    """

    def __init__(self, n: int, dt: float) -> None:
        self.n = int(n)
        self.dt = float(dt)
        self.reset(np.zeros(self.n), np.zeros(self.n))

    def reset(self, pose: np.ndarray, velocity: np.ndarray | None = None) -> None:
        """Start at a pose and velocity, with the signal taken to be there.

        Parameters
        ----------
        pose : ndarray, shape (n,)
            The start (m, rad for poses).
        velocity : ndarray, shape (n,), optional
            Its velocity (default at rest).
        """
        self.p = np.array(pose, dtype=float).reshape(self.n)
        self.v = (np.zeros(self.n) if velocity is None
                  else np.array(velocity, dtype=float).reshape(self.n))
        self._target = self.p.copy()
        self._target_vel = self.v.copy()

    def step(self, target: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One step toward the signal's new sample.

        Parameters
        ----------
        target : ndarray, shape (n,)
            The signal's sample of this step.

        Returns
        -------
        pose, velocity, acceleration : ndarray, shape (n,)
            The path at the end of the step; the acceleration is constant over it.
        """
        dt = self.dt
        target = np.asarray(target, dtype=float).reshape(self.n)
        tv = (target - self._target) / dt
        ta = (tv - self._target_vel) / dt
        self._target, self._target_vel = target.copy(), tv
        a, _ = tracking_acceleration(self.p, self.v, target, tv, ta, dt)
        self.p, self.v = integrate(self.p, self.v, a, dt)
        return self.p.copy(), self.v.copy(), a
