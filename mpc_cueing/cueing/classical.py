"""The classical washout of Reid & Nahon (1985) / Conrad & Schmidt (1971), for any platform.

Structure (one step, all channels in the body frame of mpc_cueing/CONVENTIONS.md):

* **translation** ``x``, ``y``, ``z``: the specific force (minus gravity on ``z``: ``f_z - g``)
  scaled by ``scale``, high-passed by ``s^2 / (s^2 + 2 hp_zeta hp_omega s + hp_omega^2)``
  (times ``s / (s + hp_omega_b)`` when ``hp_omega_b > 0``: third order), integrated twice to a
  displacement (see :func:`~mpc_cueing.cueing.filters.translational_washout`). Position,
  velocity and acceleration come exactly from the filter states.
* **tilt coordination** (``[tilt]``): ``tilt.scale * f_x`` and ``tilt.scale * f_y`` through the
  unit-gain 2nd-order low-pass ``lp_omega^2 / (s^2 + 2 lp_zeta lp_omega s + lp_omega^2)``,
  then ``theta = -asin(f_x,lp / g)`` and ``phi = asin(f_y,lp / g)`` (the signs of
  mpc_cueing/CONVENTIONS.md: a forward cue ``f_x > 0`` is a nose-up pitch ``theta < 0``; a left cue
  ``f_y > 0`` is ``phi > 0``), limited in angle to ``+-angle_limit`` and in rate to
  ``+-rate_limit`` per axis (``rate_limit = 0``: none; ``angle_limit = 0``: none), and in
  angular acceleration by :func:`tilt_acceleration_limit` (the head sits above the tilt
  axis: ``alpha x r`` must stay below the specific-force threshold; see :class:`TiltLimiter`).
  The tilt moves with one constant angular acceleration per step, integrated exactly, so its
  angle, rate and acceleration are one trajectory.
* **rotation** ``roll``, ``pitch``, ``yaw``: the body angular rate scaled by ``scale``,
  high-passed by ``s / (s + hp_omega)`` (``hp_omega = 0``: passed through) and integrated,
  the sampled rate reconstructed by a two-sample lag so that the rate is continuous;
  body rates are used as Euler-angle rates (small-angle reading: below 10 deg of platform tilt
  the difference is under 2 %). Roll and pitch add to the tilt angles.

The six-vector sum is mapped onto the DOFs the platform has (:attr:`Platform.dof_mask`): a
missing DOF is commanded zero and its channel is switched off in the default parameters
(on a roll/pitch/heave platform, tilt coordination alone renders the long/lat cues; on a
rail-and-yaw platform only ``x`` and ``yaw`` remain).

Discretisation: every linear block by the exact zero-order hold at the control step (see
:mod:`mpc_cueing.cueing.filters`). Trim: :meth:`ClassicalWashout.reset` takes the first sample
as the trim point of the high-pass channels (their input is the deviation from it: gravity on
``f_z``, a road slope or a constant initial turn rate give no start-up transient and the
platform starts at rest where it is), puts the tilt low-passes in the steady state of the
first sample's full specific force, and starts the tilt limiter from the platform's actual
attitude, so a sustained initial acceleration is reached by tilting at the sub-threshold
rate.

Default parameters per platform: :func:`classical_defaults`, derived from the platform's
limits (documented there); a tuned table in package data ``mpc_cueing/tuned/<platform>-
classical.json`` (the exporter's format) overrides them when present.

References
----------
Reid, L. D., & Nahon, M. A. (1985). Flight simulation motion-base drive algorithms: part 1.
UTIAS Report 296. Conrad, B., & Schmidt, S. F. (1971). A study of techniques for calculating
motion drive signals for flight simulators. NASA CR-114345. Capustiac et al., "Motion Cueing:
From Design until Implementation" (Fig. 3; Table 2 for the tilt-rate thresholds, eq. 5 for the
damping peak used below).
"""

from __future__ import annotations

import copy
import json
import math
import warnings
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..constants import G
from ..platforms.base import Platform, PlatformCommand, PlatformState
from ..signals import Sample
from ..tuned import find_tuned
from .base import CueingAlgorithm, merge_parameters
from .classical_design import _DERIVED, DESIGN_ENVELOPE, GENERIC_PARAMETERS, _derive, check_number
from .classical_design import CORNER_ORDER as CORNER_ORDER
from .classical_design import OMEGA_RANGE as OMEGA_RANGE
from .classical_design import SHARES as SHARES
from .classical_design import TILT_RATE_THRESHOLD as TILT_RATE_THRESHOLD
from .filters import (
    FilterBank,
    rotational_washout,
    tilt_low_pass,
    translational_washout,
)
from .tilt import SPECIFIC_FORCE_THRESHOLD as SPECIFIC_FORCE_THRESHOLD
from .tilt import TILT_FOLLOW_TIME as TILT_FOLLOW_TIME
from .tilt import TiltLimiter, tilt_acceleration_limit, tilt_target

__all__ = ["ClassicalWashout", "classical_defaults", "GENERIC_PARAMETERS", "DESIGN_ENVELOPE",
           "check_number", "TiltLimiter"]


def _tuned_table(platform: Platform) -> dict[str, Any] | None:
    """The shipped tuned parameters whose platform matches ``platform``'s geometry and limits
    (:func:`mpc_cueing.tuned.find_tuned`); a platform named like a preset but edited gets
    none, with a warning saying so."""
    found = find_tuned("classical", platform)
    if found.reason:
        warnings.warn(found.reason, UserWarning, stacklevel=3)
    return found.parameters


def classical_defaults(platform: Platform, *, tuned: bool = True) -> dict[str, Any]:
    """The default classical parameters for ``platform``, derived from its limits.

    Derivation (all in SI, documented so the tuner can start from it):

    1. Each DOF's half-range ``W`` (the smaller of ``|min|`` and ``max``) is shared:
       translation gets ``SHARES['translation'] = 0.5 W``; roll and pitch give 0.6 W to tilt
       coordination and 0.25 W to the rotational channel; yaw 0.8 W. Half of each DOF's
       velocity limit is the channel's velocity budget.
    2. Actuators: every pair of DOFs at their allotted extremes together, with every sign
       (corners, :data:`CORNER_ORDER` = 2: a longitudinal and a lateral cue at once, or a
       translation with its tilt), is passed through the platform's inverse kinematics; the
       allotments shrink by a common factor until every leg stays inside its stroke, and the
       velocity budgets until every leg stays below its speed limit there
       (:func:`_actuator_derating`). The per-channel bounds below are worst cases, so the
       rarer triple extremes are left to the safety layer (none occurs in the shipped
       scenarios).
    3. Translation: a critically damped 2nd-order washout (``hp_zeta = 1``,
       ``hp_omega_b = 0``; Capustiac et al. eq. 3, its damping peak eq. 5 at ``zeta = 1``) at
       ``hp_omega = 2.5`` rad/s, with the largest scale (up to 0.6) that keeps a sustained
       step of the :data:`DESIGN_ENVELOPE` inside the allotments (|x| = k a / w^2,
       |v| <= k a / (e w), |a| <= k a); see :func:`_design_translation`.
    4. Rotation: ``k / (s + w)`` with ``|angle| <= k r / w`` and rate ``<= 2 k r`` inside the
       allotments for the design rates.
    5. Tilt: angle limit 0.6 W (the smaller of roll and pitch), rate limit at the perception
       threshold of Capustiac et al. Table 2 (3 deg/s, the smaller of roll and pitch) or the
       velocity budget if smaller; low-pass 5 rad/s, ``zeta = 1`` (the rate limiter does the
       smoothing; a slower low-pass only adds lag), scale 0.6.
    6. A channel whose DOF the platform lacks gets ``scale = 0`` (tilt too, without roll and
       pitch). A DOF without finite limits keeps :data:`GENERIC_PARAMETERS`.

    Parameters
    ----------
    platform : Platform
        The platform whose DOF and actuator limits the design is derived from.
    tuned : bool
        Merge the tuned table of package data ``mpc_cueing/tuned/<name>-classical.json`` over
        the derived one when it exists.

    Returns
    -------
    dict
        A fresh nested parameter table.
    """
    try:
        key = platform.kind + json.dumps(platform.to_dict(), sort_keys=True, default=str)
    except (TypeError, ValueError):
        key = ""
    if key and key in _DERIVED:
        params = json.loads(_DERIVED[key])
    else:
        params = _derive(platform)
        if key:
            _DERIVED[key] = json.dumps(params)
    if tuned:
        table = _tuned_table(platform)
        if table is not None:
            params = merge_parameters(params, table)
    return params


class ClassicalWashout(CueingAlgorithm):
    """The classical washout: high-pass translation, tilt coordination, high-pass rotation.

    See the module docstring for the structure, discretisation, trim and default design.

    Parameters
    ----------
    platform : Platform
        The platform the washout drives (its DOFs and limits set the defaults).
    dt : float
        Control step, s.
    perception : PerceptionModel, optional
        Not used by the filter (kept for the harness).
    parameters : dict, optional
        Overrides of :func:`classical_defaults` for this platform: tables ``x``, ``y``, ``z``
        (``scale``, ``hp_omega`` rad/s, ``hp_zeta``, ``hp_omega_b`` rad/s), ``tilt``
        (``scale``, ``lp_omega`` rad/s, ``lp_zeta``, ``rate_limit`` rad/s, ``angle_limit``
        rad) and ``roll``, ``pitch``, ``yaw`` (``scale``, ``hp_omega`` rad/s).
    """

    name = "classical"
    description = ("classical washout (Reid & Nahon 1985): high-pass translation, tilt "
                   "coordination, high-pass rotation; any platform")

    def __init__(self, platform: Platform, dt: float = 0.01, perception: Any = None,
                 parameters: Mapping[str, Any] | None = None) -> None:
        self._platform_defaults = classical_defaults(platform)
        merged = merge_parameters(self._platform_defaults, parameters)
        super().__init__(platform, dt, perception, merged)

    @classmethod
    def default_parameters(cls) -> dict[str, Any]:
        """The generic table (:data:`GENERIC_PARAMETERS`); an instance starts from
        :func:`classical_defaults` of its platform instead."""
        return copy.deepcopy(GENERIC_PARAMETERS)

    def _configure(self, p: dict[str, Any]) -> None:
        dt = self.dt
        blocks = []
        for axis in ("x", "y", "z"):
            k = check_number(p, axis, "scale", nonnegative=True, where=self.name)
            w = check_number(p, axis, "hp_omega", positive=True, where=self.name)
            z = check_number(p, axis, "hp_zeta", positive=True, where=self.name)
            wb = check_number(p, axis, "hp_omega_b", nonnegative=True, where=self.name)
            blocks.append(translational_washout(k, w, z, wb, dt, f"{axis} washout"))
        self._tilt_scale = check_number(p, "tilt", "scale", nonnegative=True, where=self.name)
        lw = check_number(p, "tilt", "lp_omega", positive=True, where=self.name)
        lz = check_number(p, "tilt", "lp_zeta", positive=True, where=self.name)
        rl = check_number(p, "tilt", "rate_limit", nonnegative=True, where=self.name)
        al = check_number(p, "tilt", "angle_limit", nonnegative=True, where=self.name)
        blocks.append(tilt_low_pass(lw, lz, dt, "tilt low-pass x"))
        blocks.append(tilt_low_pass(lw, lz, dt, "tilt low-pass y"))
        for axis in ("roll", "pitch", "yaw"):
            k = check_number(p, axis, "scale", nonnegative=True, where=self.name)
            w = check_number(p, axis, "hp_omega", nonnegative=True, where=self.name)
            blocks.append(rotational_washout(k, w, dt, f"{axis} washout"))
        self.bank = FilterBank(blocks)
        self.blocks = {b.label: b for b in blocks}
        self._max_sin = math.sin(al) if 0 < al < math.pi / 2 else 1.0
        self.tilt_roll = TiltLimiter(rl, al, dt, tilt_acceleration_limit(self.platform, 3))
        self.tilt_pitch = TiltLimiter(rl, al, dt, tilt_acceleration_limit(self.platform, 4))
        self._mask = self.platform.dof_mask.astype(float)
        self._u = np.zeros(len(blocks))
        self._bias = np.zeros(len(blocks))

    @property
    def tilt_scale(self) -> float:
        """Tilt coordination's gain on the specific force (``tilt.scale``), rad per m/s^2 of
        f over g: what the tilt channel is asked for before its low-pass and limits."""
        return self._tilt_scale

    @property
    def tilt_max_sin(self) -> float:
        """``sin`` of the tilt angle limit (1 when the limit is 0 or 90 degrees or more): the
        largest ``f / g`` the tilt channel turns into an angle."""
        return self._max_sin

    @property
    def dof_mask(self) -> np.ndarray:
        """1.0 for the platform's DOFs, 0.0 for those it lacks (6,): the command is multiplied
        by it (a copy)."""
        return self._mask.copy()

    def channel_filters(self) -> dict[str, Any]:
        """The linear blocks by label (``x washout``, ``tilt low-pass x``, ``roll washout``,
        ...), each a :class:`~mpc_cueing.cueing.filters.StateSpaceFilter` with ``sos()``."""
        return dict(self.blocks)

    def _inputs(self, sample: Sample) -> np.ndarray:
        f, w = sample.f, sample.omega
        u = self._u
        u[0], u[1], u[2] = f[0], f[1], f[2] - G
        u[3], u[4] = self._tilt_scale * f[0], self._tilt_scale * f[1]
        u[5], u[6], u[7] = w[0], w[1], w[2]
        return u - self._bias

    def reset(self, initial: Sample, state: PlatformState) -> None:
        self._bias = np.zeros(8)
        u = self._inputs(initial).copy()
        # high-pass channels: the first sample is the trim point (its constant part is not
        # cued, so the platform starts at rest where it is); tilt: the full force, in trim
        self._bias[[0, 1, 2, 5, 6, 7]] = u[[0, 1, 2, 5, 6, 7]]
        self.bank.reset(u - self._bias)
        self.tilt_roll.reset(float(state.pose[3]))
        self.tilt_pitch.reset(float(state.pose[4]))

    def step(self, sample: Sample, preview: np.ndarray | None,
             state: PlatformState) -> PlatformCommand:
        y = self.bank.step(self._inputs(sample))
        # outputs: x(3) y(3) z(3) lpx(2) lpy(2) roll(3) pitch(3) yaw(3)
        th, th_r, th_a = self.tilt_pitch.step(tilt_target(y[9], "pitch", self._max_sin))
        ph, ph_r, ph_a = self.tilt_roll.step(tilt_target(y[11], "roll", self._max_sin))
        pose = np.array([y[0], y[3], y[6], ph + y[13], th + y[16], y[19]])
        vel = np.array([y[1], y[4], y[7], ph_r + y[14], th_r + y[17], y[20]])
        acc = np.array([y[2], y[5], y[8], ph_a + y[15], th_a + y[18], y[21]])
        m = self._mask
        return PlatformCommand(pose * m, vel * m, acc * m)
