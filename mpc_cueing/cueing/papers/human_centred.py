"""seeds/000 (Capustiac, Hesse, Schramm, Banabic: "A Human Centered Control Strategy for a
Driving Simulator"): the vehicle body's own roll, pitch and heave, passed through the
driver's vestibular models before they are turned into actuator strokes.

Chain (Fig. 4): recorded body roll/pitch/heave -> vestibular models -> inverse vertical
vehicle model -> desired strokes -> PI valve control -> hydraulic model -> achieved strokes.
This algorithm is the first link: it commands the *perceived* body motion as the pose

* ``roll  = roll.scale  * C_roll(s)  * phi_car``,
* ``pitch = pitch.scale * C_pitch(s) * theta_car``,
* ``z     = heave.scale * O(s)       * heave_car``,

with the semicircular-canal model ``C(s) = T_L T_a s^2 / ((T_L s + 1)(T_s s + 1)(T_a s + 1))``
(angular velocity in, sensed angular velocity out; applied to the angle it gives the angle
the driver senses, i.e. the sensed rate integrated) and the otolith model
``O(s) = K (tau_a s + 1) / ((tau_L s + 1)(tau_s s + 1))`` (specific force in, sensed specific
force out; applied to the displacement it gives the sensed heave, the double integral of the
sensed vertical acceleration). Parameters of seeds/000 Table II after Reid & Nahon (1985):
``T_L`` = 6.1 s (roll), 5.3 s (pitch), ``T_a`` = 30 s, ``T_s`` = 0.1 s (not legible in the
paper; Reid & Nahon's value); ``K`` = 0.4, ``tau_a`` = 13.2 s, ``tau_L`` = 5.33 s, ``tau_s`` =
0.66 s (the last not legible; Reid & Nahon's value). Both are flat (gain about 1) between
about 0.2 and 1.5 rad/s, so the prefilter leaves the mid-band body motion and removes the
sustained part the driver does not sense: the claim of the paper is that the strokes get
smaller.

The rest of the chain is the platform's: on ``vehicle-4post`` its inverse kinematics is the
inverse vertical vehicle model (pose -> strokes) and its hydraulic actuator model the PI valve
loop (run with the platform's hydraulic ``actuator`` model). With ``vestibular_prefilter =
false`` the body motion is commanded unfiltered (the paper's reference strokes).
Discretisation: exact ZOH (:mod:`mpc_cueing.cueing.filters`); velocities from the filter
states, accelerations by backward differences. Trim: the first sample's body pose is the
reference (the platform starts at rest at neutral and renders the motion relative to it).
Road excitation (the paper superposes it at the actuators) is not part of the pose command.

Applies to platforms with roll and pitch (``vehicle-4post``; also ``rpz-3dof``, the hexapods
and ``ideal-6dof``); raises :class:`ConfigError` otherwise (``rail-yaw-2dof``). Needs the
trajectory columns ``attitude`` and ``heave``.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from typing import Any

import numpy as np

from ...platforms.base import Platform, PlatformCommand, PlatformState
from ...signals import Sample
from ..base import ConfigError, CueingAlgorithm, merge_parameters
from ..classical import check_number
from ..filters import FilterBank, PathFollower, StateSpaceFilter, from_transfer_function

__all__ = ["HumanCentred", "canal_filter", "otolith_filter"]


def canal_filter(T_L: float, T_a: float, T_s: float, dt: float,
                 label: str = "canal") -> StateSpaceFilter:
    """``T_L T_a s^2 / ((T_L s + 1)(T_s s + 1)(T_a s + 1))`` at ``dt`` (exact ZOH)."""
    den = np.polymul(np.polymul([T_L, 1.0], [T_s, 1.0]), [T_a, 1.0])
    return from_transfer_function([T_L * T_a, 0.0, 0.0], den, dt, label)


def otolith_filter(K: float, tau_a: float, tau_L: float, tau_s: float, dt: float,
                   label: str = "otolith") -> StateSpaceFilter:
    """``K (tau_a s + 1) / ((tau_L s + 1)(tau_s s + 1))`` at ``dt`` (exact ZOH)."""
    den = np.polymul([tau_L, 1.0], [tau_s, 1.0])
    return from_transfer_function([K * tau_a, K], den, dt, label)


_DEFAULTS: dict[str, Any] = {
    "vestibular_prefilter": True,
    "canal": {"T_L_roll": 6.1, "T_L_pitch": 5.3, "T_a": 30.0, "T_s": 0.1},
    "otolith": {"K": 0.4, "tau_a": 13.2, "tau_L": 5.33, "tau_s": 0.66},
    "roll": {"scale": 1.0},
    "pitch": {"scale": 1.0},
    "heave": {"scale": 1.0},
}


class HumanCentred(CueingAlgorithm):
    """seeds/000: command the vestibularly prefiltered body roll, pitch and heave.

    Parameters (SI): ``vestibular_prefilter`` (bool), ``canal`` (``T_L_roll``, ``T_L_pitch``,
    ``T_a``, ``T_s``, s), ``otolith`` (``K``, ``tau_a``, ``tau_L``, ``tau_s``, s), and
    ``roll``/``pitch``/``heave`` ``scale``.
    """

    name = "human-centred-000"
    description = ("seeds/000 human-centred strategy: vestibular prefilter of the body "
                   "roll/pitch/heave, to strokes through the platform's inverse model "
                   "(vehicle-4post)")
    requires = ("attitude", "heave")

    def __init__(self, platform: Platform, dt: float = 0.01, perception: Any = None,
                 parameters: Mapping[str, Any] | None = None) -> None:
        missing = [d for d in ("roll", "pitch") if d not in platform.dofs]
        if missing:
            raise ConfigError(f"{self.name}: platform {platform.name!r} has no "
                              f"{' or '.join(missing)} DOF; the strategy renders the body's "
                              "roll, pitch and heave")
        super().__init__(platform, dt, perception,
                         merge_parameters(self.default_parameters(), parameters))

    @classmethod
    def default_parameters(cls) -> dict[str, Any]:
        return copy.deepcopy(_DEFAULTS)

    def _configure(self, p: dict[str, Any]) -> None:
        nm, dt = self.name, self.dt
        pre = p["vestibular_prefilter"]
        if not isinstance(pre, bool):
            raise ConfigError(f"{nm}: parameter 'vestibular_prefilter' must be true or false, "
                              f"got {pre!r}")
        self.prefilter = pre
        c = {k: check_number(p, "canal", k, positive=True, where=nm) for k in p["canal"]}
        o = {k: check_number(p, "otolith", k, positive=True, where=nm) for k in p["otolith"]}
        self.scales = np.array([check_number(p, a, "scale", where=nm)
                                for a in ("heave", "roll", "pitch")])
        if pre:
            blocks = [otolith_filter(o["K"], o["tau_a"], o["tau_L"], o["tau_s"], dt,
                                     "otolith (heave)"),
                      canal_filter(c["T_L_roll"], c["T_a"], c["T_s"], dt, "canal (roll)"),
                      canal_filter(c["T_L_pitch"], c["T_a"], c["T_s"], dt, "canal (pitch)")]
            self.bank: FilterBank | None = FilterBank(blocks)
            self.blocks = {b.label: b for b in blocks}
        else:
            self.bank, self.blocks = None, {}
        self._mask = self.platform.dof_mask.astype(float)
        self._u0 = np.zeros(3)

    def channel_filters(self) -> dict[str, StateSpaceFilter]:
        """The vestibular prefilter blocks by label, with ``sos()`` for the exporter."""
        return dict(self.blocks)

    def _inputs(self, sample: Sample) -> np.ndarray:
        att = sample.extras["attitude"]
        return np.array([float(sample.extras["heave"]), float(att[0]), float(att[1])]) - self._u0

    def reset(self, initial: Sample, state: PlatformState) -> None:
        # the first sample is the trim point: the body pose relative to it is rendered
        self._u0 = np.zeros(3)
        self._u0 = self._inputs(initial)
        u = np.zeros(3)
        if self.bank is not None:
            self.bank.reset(u)
        self._prev_u = u
        self._prev_rate = np.zeros(3)
        self._path = PathFollower(3, self.dt)

    def step(self, sample: Sample, preview: np.ndarray | None,
             state: PlatformState) -> PlatformCommand:
        u = self._inputs(sample)
        if self.bank is not None:
            y = self.bank.step(u)  # (value, rate) per block: heave, roll, pitch
            val, rate = y[0::2] * self.scales, y[1::2] * self.scales
            # the rates are filter states (continuous): their change is the step's mean
            # acceleration
            acc = (rate - self._prev_rate) / self.dt
        else:
            # a static map of the sampled input: a consistent path follows it
            val, rate, acc = self._path.step(u * self.scales)
        self._prev_u, self._prev_rate = u, rate
        m = self._mask
        pose = np.array([0.0, 0.0, val[0], val[1], val[2], 0.0]) * m
        vel = np.array([0.0, 0.0, rate[0], rate[1], rate[2], 0.0]) * m
        accel = np.array([0.0, 0.0, acc[0], acc[1], acc[2], 0.0]) * m
        return PlatformCommand(pose, vel, accel)
