"""Capustiac et al., "Motion Cueing: From Design until Implementation": the
roll/pitch/heave classical motion cueing of its Fig. 3, and the filter design from workspace
and perception thresholds of its eq. 3-5.

Strategy (Fig. 3), in mpc_cueing/CONVENTIONS.md signs:

* longitudinal and lateral specific force, scaled (``tilt.scale``) and low-passed
  (``lp_omega^2 / (s^2 + 2 lp_zeta lp_omega s + lp_omega^2)``), give the tilt angles
  ``theta = -asin(f_x / g)`` and ``phi = asin(f_y / g)`` (eq. 1-2; the paper writes
  ``alpha = asin(a / g)`` in its own signs), rate-limited to the perception thresholds of
  Table 2 (roll 3 deg/s, pitch 3.6 deg/s) and limited in angle;
* the roll and pitch rates are scaled and high-passed, ``k s^2 / (s^2 + 2 zeta w s + w^2)``
  (``roll``/``pitch``: ``scale``, ``hp_omega``, ``hp_zeta``; ``hp_zeta = 0`` gives the
  first-order ``k s / (s + w)`` instead), integrated and added to the tilt angles;
* the vertical specific force ``f_z - g`` is high-passed by the eq. 3 filter (``heave``:
  ``z / a = k / (s^2 + 2 zeta w s + w^2)``, the double-integrated 2nd-order high-pass),
  rate-limited (``heave.rate_limit``) and gives the heave displacement.

Design (:func:`design_filters`, the defaults of :func:`rpz_defaults`): every one of these
filters from eq. 3-5 with the platform's workspace and Table 2's thresholds: the tilt
low-passes and the rate high-passes from the roll/pitch half-range and Table 2's rate
thresholds, the heave high-pass from the z half-range and Table 2's 0.01 g; the heave rate
limit is the actuators' speed (the paper's 1 m/s; Table 2 has no heave velocity threshold).
:func:`design_washout_filter` is the earlier single-channel heave design (its velocity bound
chosen, not the paper's), kept for the tuner's starting point.

Applies to platforms with roll and pitch (the paper's ``rpz-3dof``; also ``vehicle-4post``,
the hexapods and ``ideal-6dof``, where x, y and yaw stay at zero); a platform without roll or
pitch (``rail-yaw-2dof``) raises :class:`ConfigError`. All linear blocks are exact-ZOH
discretisations (:mod:`mpc_cueing.cueing.filters`).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from ...constants import G
from ...platforms.base import Platform, PlatformCommand, PlatformState
from ...signals import Sample
from ..base import ConfigError, CueingAlgorithm, merge_parameters
from ..classical import TiltLimiter, check_number, tilt_acceleration_limit, tilt_target
from ..filters import (
    FilterBank,
    rotational_washout,
    tilt_low_pass,
    translational_washout,
)
from .rpz_design import HEAVE_DESIGN_STEP as HEAVE_DESIGN_STEP
from .rpz_design import (
    HEAVE_THRESHOLD,
    LIMITS_001,
    PITCH_RATE_THRESHOLD,
    ROLL_RATE_THRESHOLD,
    TABLE_2,
    ChannelDesign,
    FilterDesign,
    FilterSet,
    design_channel,
    design_filters,
    design_washout_filter,
    simulate_design_step,
)
from .rpz_design import HEAVE_VELOCITY_THRESHOLD as HEAVE_VELOCITY_THRESHOLD

__all__ = ["FilterDesign", "design_washout_filter", "simulate_design_step", "RPZWashout",
           "ChannelDesign", "FilterSet", "design_channel", "design_filters", "TABLE_2",
           "LIMITS_001",
           "rpz_defaults", "HEAVE_THRESHOLD", "ROLL_RATE_THRESHOLD", "PITCH_RATE_THRESHOLD"]


# ---------------------------------------------------------------------- defaults
def rpz_defaults(platform: Platform) -> dict[str, Any]:
    """Parameters of :class:`RPZWashout` for ``platform``: :func:`design_filters` on its
    limits with Table 2's thresholds (:meth:`FilterSet.parameters`).

    A platform without finite limits gets the paper's numbers (7 deg, 0.175 m, 1 m/s); one
    without heave gets a heave scale of 0.

    Parameters
    ----------
    platform : Platform
        The platform (its limits set the design).
    """
    out = design_filters(platform).parameters()
    if not platform.dof_mask[2]:
        out["heave"]["scale"] = 0.0
    return out


_GENERIC: dict[str, Any] = {
    "heave": {"scale": 0.5, "hp_omega": 2.0, "hp_zeta": 2.0, "rate_limit": 0.5},
    "tilt": {"scale": 0.6, "lp_omega": 5.0, "lp_zeta": 1.0,
             "roll_rate_limit": ROLL_RATE_THRESHOLD, "pitch_rate_limit": PITCH_RATE_THRESHOLD,
             "angle_limit": math.radians(4.2)},
    "roll": {"scale": 0.5, "hp_omega": 1.0, "hp_zeta": 2.0},
    "pitch": {"scale": 0.5, "hp_omega": 1.0, "hp_zeta": 2.0},
}


class RPZWashout(CueingAlgorithm):
    """Capustiac et al. Fig. 3: tilt coordination, high-passed roll/pitch rates, high-passed heave.

    Parameters (SI): ``heave`` (``scale``, ``hp_omega`` rad/s, ``hp_zeta``, ``rate_limit``
    m/s, 0 = none), ``tilt`` (``scale``, ``lp_omega`` rad/s, ``lp_zeta``,
    ``roll_rate_limit`` and ``pitch_rate_limit`` rad/s, 0 = none, ``angle_limit`` rad,
    0 = none), ``roll`` and ``pitch`` (``scale``, ``hp_omega`` rad/s, ``hp_zeta``: > 0 the
    second-order high-pass, 0 the first-order one). Defaults: :func:`rpz_defaults`
    (:func:`design_filters` on the platform).

    Parameters
    ----------
    platform : Platform
        The platform it drives (it must have roll and pitch).
    dt : float
        Control step, s.
    perception : PerceptionModel, optional
        Not read: the filters act on the vehicle's motion.
    parameters : dict, optional
        Overrides of the defaults (the tables above, SI).
    """

    name = "rpz-washout-001"
    description = ("Capustiac et al. roll/pitch/heave washout (Fig. 3) with the eq. 3-5 filter "
                   "design; platforms with roll and pitch")

    def __init__(self, platform: Platform, dt: float = 0.01, perception: Any = None,
                 parameters: Mapping[str, Any] | None = None) -> None:
        missing = [d for d in ("roll", "pitch") if d not in platform.dofs]
        if missing:
            raise ConfigError(f"{self.name}: platform {platform.name!r} has no "
                              f"{' or '.join(missing)} DOF; this strategy renders cues by roll "
                              "and pitch tilt (use classical or rail-yaw-002 there)")
        merged = merge_parameters(rpz_defaults(platform), parameters)
        super().__init__(platform, dt, perception, merged)

    @classmethod
    def default_parameters(cls) -> dict[str, Any]:
        return copy.deepcopy(_GENERIC)

    def _configure(self, p: dict[str, Any]) -> None:
        dt, nm = self.dt, self.name
        k = check_number(p, "heave", "scale", nonnegative=True, where=nm)
        w = check_number(p, "heave", "hp_omega", positive=True, where=nm)
        z = check_number(p, "heave", "hp_zeta", positive=True, where=nm)
        hr = check_number(p, "heave", "rate_limit", nonnegative=True, where=nm)
        self._tilt_scale = check_number(p, "tilt", "scale", nonnegative=True, where=nm)
        lw = check_number(p, "tilt", "lp_omega", positive=True, where=nm)
        lz = check_number(p, "tilt", "lp_zeta", positive=True, where=nm)
        rr = check_number(p, "tilt", "roll_rate_limit", nonnegative=True, where=nm)
        pr = check_number(p, "tilt", "pitch_rate_limit", nonnegative=True, where=nm)
        al = check_number(p, "tilt", "angle_limit", nonnegative=True, where=nm)
        blocks = [translational_washout(k, w, z, 0.0, dt, "heave washout"),
                  tilt_low_pass(lw, lz, dt, "tilt low-pass x"),
                  tilt_low_pass(lw, lz, dt, "tilt low-pass y")]
        self._second_order = []
        for axis in ("roll", "pitch"):
            ks = check_number(p, axis, "scale", nonnegative=True, where=nm)
            ws = check_number(p, axis, "hp_omega", nonnegative=True, where=nm)
            zs = check_number(p, axis, "hp_zeta", nonnegative=True, where=nm)
            if zs > 0:
                if ws <= 0:
                    raise ConfigError(f"{nm}: parameter '{axis}.hp_omega' must be positive "
                                      f"for the second-order high-pass (hp_zeta > 0), got {ws}")
                # k s^2 / (s^2 + 2 zeta w s + w^2) on the rate, integrated: the angle is the
                # velocity output of k / (s^2 + 2 zeta w s + w^2) fed with the rate
                blocks.append(translational_washout(ks, ws, zs, 0.0, dt, f"{axis} washout"))
            else:
                blocks.append(rotational_washout(ks, ws, dt, f"{axis} washout"))
            self._second_order.append(zs > 0)
        self.bank = FilterBank(blocks)
        self.blocks = {b.label: b for b in blocks}
        self._max_sin = math.sin(al) if 0 < al < math.pi / 2 else 1.0
        acc = self.platform.limits.acceleration
        self.tilt_roll = TiltLimiter(rr, al, dt, tilt_acceleration_limit(self.platform, 3))
        self.tilt_pitch = TiltLimiter(pr, al, dt, tilt_acceleration_limit(self.platform, 4))
        zlo, zhi = self.platform.limits.position[2]
        zlim = float(min(-zlo, zhi)) if self.platform.dof_mask[2] else 0.0
        self._heave = TiltLimiter(hr, zlim if math.isfinite(zlim) and zlim > 0 else 0.0, dt,
                                  0.5 * float(acc[2]))
        if not (math.isfinite(zlim) and zlim > 0):
            self._heave.amax = math.inf
        self._mask = self.platform.dof_mask.astype(float)
        self._u = np.zeros(5)
        self._bias = np.zeros(5)

    def channel_filters(self) -> dict[str, Any]:
        """The linear blocks by label, each with ``sos()`` for the exporter."""
        return dict(self.blocks)

    def _inputs(self, sample: Sample) -> np.ndarray:
        f, w = sample.f, sample.omega
        u = self._u
        u[0] = f[2] - G
        u[1], u[2] = self._tilt_scale * f[0], self._tilt_scale * f[1]
        u[3], u[4] = w[0], w[1]
        return u - self._bias

    def reset(self, initial: Sample, state: PlatformState) -> None:
        # the first sample is the trim point of the high-pass channels (heave, roll, pitch);
        # the tilt low-passes start in the steady state of the full force
        self._bias = np.zeros(5)
        u = self._inputs(initial).copy()
        self._bias[[0, 3, 4]] = u[[0, 3, 4]]
        self.bank.reset(u - self._bias)
        self.tilt_roll.reset(float(state.pose[3]))
        self.tilt_pitch.reset(float(state.pose[4]))
        self._heave.reset(float(state.pose[2]))
        self._prev_rot_rate = np.zeros(2)

    def step(self, sample: Sample, preview: np.ndarray | None,
             state: PlatformState) -> PlatformCommand:
        y = self.bank.step(self._inputs(sample))
        # outputs: heave(3) lpx(2) lpy(2) roll(3) pitch(3)
        zt = y[0]
        z, zr, za = self._heave.step(zt)
        if abs(z - zt) <= 1e-12 * max(1.0, abs(zt)):  # not limited: the filter's exact rates
            zr, za = y[1], y[2]
            self._heave.rate = zr
        th, th_r, th_a = self.tilt_pitch.step(tilt_target(y[3], "pitch", self._max_sin))
        ph, ph_r, ph_a = self.tilt_roll.step(tilt_target(y[5], "roll", self._max_sin))
        rot = []
        for i, j in enumerate((7, 10)):
            if self._second_order[i]:
                # outputs (integral of the angle, angle, rate): the angle's acceleration is
                # the rate's change over the step
                ang, rate = y[j + 1], y[j + 2]
                rot.append((ang, rate, (rate - self._prev_rot_rate[i]) / self.dt))
                self._prev_rot_rate[i] = rate
            else:
                rot.append((y[j], y[j + 1], y[j + 2]))
        (ra, rr_, racc), (pa, pr_, pacc) = rot
        pose = np.array([0.0, 0.0, z, ph + ra, th + pa, 0.0])
        vel = np.array([0.0, 0.0, zr, ph_r + rr_, th_r + pr_, 0.0])
        acc = np.array([0.0, 0.0, za, ph_a + racc, th_a + pacc, 0.0])
        m = self._mask
        return PlatformCommand(pose * m, vel * m, acc * m)
