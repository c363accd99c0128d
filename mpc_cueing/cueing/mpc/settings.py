"""The settings of :class:`~mpc_cueing.cueing.mpc.controller.MPCCueing`, as frozen dataclasses.

One dataclass per table of the controller's parameter dict (``weights``, ``constraints``,
``solver``, ...) and :class:`MPCSettings` holding them, in the manner of do-mpc's controller
settings and acados' OCP options: each field says what it does, its unit and why its default
is what it is, and each dataclass checks itself when it is made, raising a one-line
:class:`~mpc_cueing.cueing.base.ConfigError` that names the dotted parameter.

The dict interface is the same one: :meth:`MPCSettings.from_dict` takes a (partial) parameter
table, as config files and the tuner's dotted names give it, and :meth:`MPCSettings.to_dict`
gives the full table back (:meth:`MPCCueing.default_parameters` is
``MPCSettings().to_dict()``). Times are s, angles rad, rates rad/s; the weights are on
quantities over their limits (DOF position, velocity and acceleration limits of the platform)
or in the perception model's perceived thresholds, per second of the horizon.

The groups of what is done with the preview window (:class:`PredictorSettings`,
:class:`HoldSettings`) are in :mod:`~mpc_cueing.cueing.mpc.preview_settings`, the value checks
and the groups' shared base in :mod:`~mpc_cueing.cueing.mpc.settings_checks`; both groups are
re-exported here. The file is a little over 500 lines because it is the reference of the
other groups: every field with its documentation, in one place.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ...qp import BACKENDS, DEFAULTS
from ...qp.piqp_qpif import PIQPSettings
from ..base import ConfigError, merge_parameters
from .preview_settings import HoldSettings, PredictorSettings
from .rescue import RESCUE_DEFAULTS
from .settings_checks import (
    SIX_ONES,
    SettingsGroup,
    is_int,
    is_number,
    number,
    numbers,
    per_channel,
    positive,
    six_weights,
)

__all__ = ["MPCSettings", "HorizonSettings", "WeightSettings", "ConstraintSettings",
           "SolverSettings", "FalseCueSettings", "FallbackSettings", "LinearisationSettings",
           "PredictorSettings", "HoldSettings"]


@dataclass(frozen=True)
class HorizonSettings(SettingsGroup):
    """The prediction horizon and its move blocks (the top-level ``horizon``, ``n_blocks``
    and ``first_block`` parameters).

    Attributes
    ----------
    horizon : float
        Prediction horizon, s; a multiple of the control step, of at least two steps. The 3 s
        default plans across the next turn or braking of a road vehicle.
    n_blocks : int
        Move blocks over the horizon (the inputs are constant over a block, one acceleration
        per DOF each). 16 blocks on six DOFs keep the QP at 96 inputs, small enough for a
        dense active-set solve every step.
    first_block : float
        Length of the first block, s (a multiple of the control step; ``n_blocks *
        first_block <= horizon``); the others grow geometrically to fill the horizon (uniform
        when ``n_blocks * first_block == horizon``; see
        :func:`~mpc_cueing.cueing.mpc.model.make_blocks`). The default is one control step at
        100 Hz: a longer first block applies its mean acceleration over several steps, early,
        and cannot follow short events such as a road's bumps.
    """

    horizon: float = 3.0
    n_blocks: int = 16
    first_block: float = 0.01

    def _validate(self) -> None:
        positive(self.horizon, "horizon")
        if not is_int(self.n_blocks) or self.n_blocks < 1:
            raise ConfigError(f"mpc: n_blocks must be a positive integer, got "
                              f"{self.n_blocks!r}")
        positive(self.first_block, "first_block")

    def steps(self, dt: float) -> tuple[int, int]:
        """The horizon and the first block in control steps.

        Parameters
        ----------
        dt : float
            Control step, s.

        Returns
        -------
        (int, int)
            The horizon ``H`` and the first block's length, in steps.

        Raises
        ------
        ConfigError
            When the horizon or the first block is not a multiple of ``dt``, the horizon is
            shorter than two steps, or the blocks do not fit in it.
        """
        H = positive(self.horizon, "horizon") / dt
        if abs(H - round(H)) > 1e-6 or round(H) < 2:
            raise ConfigError(f"mpc: horizon must be a multiple of dt = {dt} s of at least two "
                              f"steps, got {self.horizon!r}")
        H = int(round(H))
        nb = self.n_blocks
        if not 1 <= nb <= H:
            raise ConfigError(f"mpc: n_blocks must be an integer in 1..{H}, got {nb!r}")
        fb = positive(self.first_block, "first_block") / dt
        if abs(fb - round(fb)) > 1e-6 or round(fb) * nb > H:
            raise ConfigError(f"mpc: first_block must be a multiple of dt with n_blocks * "
                              f"first_block <= horizon, got {self.first_block!r}")
        return H, int(round(fb))


@dataclass(frozen=True)
class WeightSettings(SettingsGroup):
    """The cost's weights (``weights``).

    Each weight is per second of the horizon; a "number or six" is one value for every DOF
    or one per DOF x, y, z, roll, pitch, yaw (of which the MPC uses the platform's).

    Attributes
    ----------
    perceived : sequence of 6 floats
        Weights of the perceived error on the channels f_x, f_y, f_z, omega_x, omega_y,
        omega_z, in perceived thresholds: the cueing objective; all equal by default.
    perceived_decay_time : float or sequence of 6 floats
        s; when positive the perceived-error weight of a channel decays as ``exp(-t / T)``
        over the horizon, so the far prediction counts less, for previews that are guesses;
        0 (the default, for a true preview) = none.
    position, velocity, acceleration : float or sequence of 6 floats
        Washout and effort: weights on the DOF position, velocity and acceleration over their
        limits. Small next to the perceived error, so the washout yields to a cue; the
        acceleration (or the jerk) weight must be positive to keep the QP strictly convex.
    jerk : float or sequence of 6 floats
        Weight on the change of acceleration from block to block, over ``a_max`` per second;
        a small one smooths the plan without lagging it.
    terminal_position, terminal_velocity : float or sequence of 6 floats
        Weights, s, on the DOF position and velocity at the horizon's end. The default yaw
        weight is 100 times the others': a horizon that cannot see the next turn must not
        leave the yaw at its limit after one turn.
    """

    perceived: Any = SIX_ONES
    perceived_decay_time: Any = 0.0
    position: Any = 0.05
    velocity: Any = 0.02
    acceleration: Any = 0.002
    jerk: Any = 1e-4
    terminal_position: Any = (0.5, 0.5, 0.5, 0.5, 0.5, 50.0)
    terminal_velocity: Any = 0.5

    def _validate(self) -> None:
        six_weights(self.perceived, "weights.perceived")
        per_channel(self.perceived_decay_time, "weights.perceived_decay_time")
        for key in ("position", "velocity", "acceleration", "jerk", "terminal_position",
                    "terminal_velocity"):
            value = getattr(self, key)
            v = numbers(value, f"weights.{key}",
                        "a non-negative number or six (x, y, z, roll, pitch, yaw)")
            if v.shape not in ((), (6,)) or np.any(v < 0) or not np.all(np.isfinite(v)):
                raise ConfigError(f"mpc: weights.{key} must be a non-negative number or six "
                                  f"(x, y, z, roll, pitch, yaw), got {value!r}")
        if np.asarray(self.acceleration).min() <= 0 and np.asarray(self.jerk).min() <= 0:
            raise ConfigError("mpc: weights.acceleration or weights.jerk must be positive "
                              "(the QP needs a positive definite input weight)")


@dataclass(frozen=True)
class ConstraintSettings(SettingsGroup):
    """The QP's constraint rows (``constraints``).

    Attributes
    ----------
    points : int
        Constraint instants in the horizon: the block ends, thinned geometrically to this
        many (dense at the start). Eight keep the rows few, and the solve's cost grows with
        them; between the instants, every move applied is still checked against the limits
        (:mod:`~mpc_cueing.cueing.mpc.safety`).
    margin : float
        Fraction of each limit kept free, in [0, 0.5): room for the linearisation's error and
        the solver's tolerance.
    actuators : bool
        Whether the actuator length and speed rows (through the leg Jacobian) are in the QP;
        on by default, since the DOF box alone does not keep a hexapod's legs in their strokes.
    tilt_rate_limit : float
        Bound on the roll and pitch rates, rad/s (0, the default, = none): tilt coordination
        above the canals' threshold is a false cue, but the perceived error already costs it.
    terminal : {"rest", "none"}
        ``"rest"``: at rest inside the limits at the horizon's end, so the plan always leaves
        a way to stop; ``"none"``: no terminal rows.
    soft_penalty, terminal_penalty : float
        Weights of the squared slacks of the soft rows and of the terminal rows, in limit
        units: large, so a slack is only used when the hard problem has no solution.
    relinearise_every : int
        Control steps between new actuator Jacobians: the rows' bounds follow the exact leg
        lengths of the predicted plan every step, their slopes are refreshed at this
        interval, because a new ``A`` costs the solver a refactorisation.
    model_tilt_limit : float
        The soft limit, rad, of a roll or pitch DOF the platform does not limit (0 = none):
        the prediction model is linearised about level, and an unlimited tilt would let the
        plan leave the model's domain and diverge.
    """

    points: int = 8
    margin: float = 0.01
    actuators: bool = True
    tilt_rate_limit: float = 0.0
    terminal: str = "rest"
    soft_penalty: float = 1e6
    terminal_penalty: float = 1e2
    relinearise_every: int = 10
    model_tilt_limit: float = 0.3

    def _validate(self) -> None:
        if not isinstance(self.points, int) or self.points < 1:
            raise ConfigError(f"mpc: constraints.points must be a positive integer, got "
                              f"{self.points!r}")
        if not 0.0 <= number(self.margin, "constraints.margin") < 0.5:
            raise ConfigError(f"mpc: constraints.margin must be in [0, 0.5), got "
                              f"{self.margin!r}")
        if not isinstance(self.actuators, bool):
            raise ConfigError("mpc: constraints.actuators must be true or false")
        if not isinstance(self.relinearise_every, int) or self.relinearise_every < 1:
            raise ConfigError(f"mpc: constraints.relinearise_every must be a positive integer "
                              f"(steps), got {self.relinearise_every!r}")
        mtl = self.model_tilt_limit
        if not is_number(mtl) or not mtl >= 0:
            raise ConfigError(f"mpc: constraints.model_tilt_limit must be a number >= 0 rad "
                              f"(0 = none), got {mtl!r}")
        if self.terminal not in ("rest", "none"):
            raise ConfigError(f"mpc: constraints.terminal must be 'rest' or 'none', got "
                              f"{self.terminal!r}")
        for key in ("soft_penalty", "terminal_penalty"):
            if not number(getattr(self, key), f"constraints.{key}") > 0:
                raise ConfigError(f"mpc: constraints.{key} must be positive, got "
                                  f"{getattr(self, key)!r}")
        tilt = number(self.tilt_rate_limit, "constraints.tilt_rate_limit")
        if tilt < 0 or not math.isfinite(tilt):
            raise ConfigError("mpc: constraints.tilt_rate_limit must be >= 0 rad/s (0 = none)")


@dataclass(frozen=True)
class SolverSettings(SettingsGroup):
    """The QP backend and what is done with its answers (``solver``).

    Every answer is checked before anything keeps it (finite, inside its rows); a failure of
    any kind, an exception of the backend included, falls back, is counted in the
    controller's diagnostics and resets the solver, so the next step starts clean.

    Attributes
    ----------
    backend : {"daqp", "osqp", "piqp"}
        ``"daqp"`` (the default): DAQP, a dual active-set method, exact and warm started from
        the last working set, the faster real-time backend on the default problem; the soft
        rows' slack variables are DAQP's own soft rows (``daqp.soft_slacks``, on by default:
        the same problem with a third of the variables);
        ``"osqp"``: OSQP, ADMM on the sparse problem, finished exactly by DAQP from its active
        set (``osqp.finish``), the one for long horizons and many blocks, where the dense
        active-set factorisation grows; ``"piqp"``: interior point, the reference.
    max_time_ms : float
        The time budget of a solve, ms, enforced inside it by the backend's own time limit; a
        solve that runs out falls back. Half the 10 ms step at 100 Hz by default, leaving the
        rest of the step to the model and the I/O; 0 = none. Not for ``piqp``, which is not
        a real-time backend.
    whiten : bool
        Whether the solver works in inputs whose Hessian block is the identity
        (:mod:`~mpc_cueing.cueing.mpc.whiten`): OSQP converges where it would not, and DAQP's
        own factorisation of the Hessian becomes a division. On by default.
    accept_inaccurate : bool
        Whether a solve that stops at OSQP's inaccurate tolerance is applied (the default: its
        first move is still checked) or falls back.
    rescue : {"none", "piqp"}
        ``"piqp"``: a solve OSQP stops short on is solved again by PIQP
        (:mod:`~mpc_cueing.cueing.mpc.rescue`) with ``rescue_settings``; off by default,
        since the DAQP finish already makes OSQP's answers exact.
    rescue_settings : dict
        PIQP settings of the rescue.
    daqp, osqp, piqp : dict
        Each backend's settings (:mod:`mpc_cueing.qp`); unknown keys and bad values are
        refused by name.
    """

    backend: str = "daqp"
    max_time_ms: float = 5.0
    whiten: bool = True
    accept_inaccurate: bool = True
    rescue: str = "none"
    rescue_settings: dict[str, Any] = field(default_factory=lambda: dict(RESCUE_DEFAULTS))
    daqp: dict[str, Any] = field(default_factory=lambda: dict(DEFAULTS["daqp"]))
    osqp: dict[str, Any] = field(default_factory=lambda: dict(DEFAULTS["osqp"]))
    piqp: dict[str, Any] = field(default_factory=lambda: dict(DEFAULTS["piqp"]))

    def _validate(self) -> None:
        if self.backend not in BACKENDS:
            raise ConfigError(f"mpc: solver.backend must be one of {', '.join(BACKENDS)}, got "
                              f"{self.backend!r}")
        mt = self.max_time_ms
        if not is_number(mt) or not 0 <= mt < math.inf:
            raise ConfigError(f"mpc: solver.max_time_ms must be a number >= 0 (0 = no limit), "
                              f"got {mt!r}")
        for key in ("whiten", "accept_inaccurate"):
            if not isinstance(getattr(self, key), bool):
                raise ConfigError(f"mpc: solver.{key} must be true or false, got "
                                  f"{getattr(self, key)!r}")
        if self.rescue not in ("piqp", "none"):
            raise ConfigError(f"mpc: solver.rescue must be 'piqp' or 'none', got "
                              f"{self.rescue!r}")
        for key, cls in [(b, BACKENDS[b][0]) for b in BACKENDS] + [("rescue_settings", None)]:
            try:
                if cls is None:
                    PIQPSettings.from_mapping({**RESCUE_DEFAULTS, **self.rescue_settings})
                else:
                    cls(getattr(self, key))
            except ValueError as exc:
                raise ConfigError(f"mpc: solver.{key}: {exc}") from None


@dataclass(frozen=True)
class FalseCueSettings(SettingsGroup):
    """The false-cue hinge (``false_cue``, :mod:`~mpc_cueing.cueing.mpc.false_cue`).

    A rotation the vehicle does not make, or of the opposite sign, costs linearly beyond the
    band ``[-threshold, threshold]`` perceived thresholds, widened to the vehicle's own
    perceived rate; rotation below the canals' threshold stays free and the quadratic error
    cost is unchanged. ``force_weight`` does the same for the otoliths' specific force (the
    force a tilt or a washout gives that the vehicle does not have). The C export carries
    it; the offline design does not.

    Attributes
    ----------
    weight : float or sequence of 3 floats
        Cost of the simulator's perceived rotation rate (omega_x, omega_y, omega_z) beyond the
        band, per perceived threshold, per second; 0 (the default) = off.
    force_weight : float or sequence of 3 floats
        The same for the perceived specific force (f_x, f_y, f_z); 0 (the default) = off.
    tilt_weight : float
        Cost of the perceived f_z deviation a held roll or pitch tilt gives beyond the band
        (``G0 g (1 - cos tilt)``, which the level linearisation does not see), per f_z
        threshold, per second; 0 (the default) = off. Needs ``threshold`` > 0.
    points : int
        Hinge instants in the horizon (16: as many as the default blocks).
    threshold : float
        Half-width of the band, in the perception model's perceived thresholds (1: the
        threshold itself).
    """

    weight: Any = 0.0
    force_weight: Any = 0.0
    tilt_weight: float = 0.0
    points: int = 16
    threshold: float = 1.0

    def _validate(self) -> None:
        for key, names in (("weight", "omega_x, omega_y, omega_z"),
                           ("force_weight", "f_x, f_y, f_z")):
            value = getattr(self, key)
            try:
                fcw = None if isinstance(value, bool) else np.asarray(value, float)
            except (TypeError, ValueError):
                fcw = None
            if (fcw is None or fcw.shape not in ((), (3,)) or np.any(fcw < 0)
                    or not np.all(np.isfinite(fcw))):
                raise ConfigError(f"mpc: false_cue.{key} must be a non-negative number or "
                                  f"three ({names}; 0 = off), got {value!r}")
        if not is_int(self.points) or self.points < 1:
            raise ConfigError(f"mpc: false_cue.points must be a positive integer, got "
                              f"{self.points!r}")
        fct = self.threshold
        if not is_number(fct) or not 0 <= fct < math.inf:
            raise ConfigError(f"mpc: false_cue.threshold must be a number >= 0 (in perceived "
                              f"thresholds), got {fct!r}")
        tw = self.tilt_weight
        if not is_number(tw) or not 0 <= tw < math.inf:
            raise ConfigError(f"mpc: false_cue.tilt_weight must be a number >= 0 (per f_z "
                              f"threshold per second; 0 = off), got {tw!r}")
        if tw > 0 and fct == 0:
            raise ConfigError("mpc: false_cue.tilt_weight needs false_cue.threshold > 0 (a "
                              "tilt's f_z deviation is quadratic at level: no slope to hinge)")


@dataclass(frozen=True)
class FallbackSettings(SettingsGroup):
    """The safe washout (``fallback``, :mod:`~mpc_cueing.cueing.mpc.safety`).

    Attributes
    ----------
    washout_frequency : float
        Natural frequency, Hz, of the critically damped return to neutral after braking: a
        slow return (a few seconds), so that the washout is not itself a strong cue.
    """

    washout_frequency: float = 0.3

    def _validate(self) -> None:
        if not number(self.washout_frequency, "fallback.washout_frequency") > 0:
            raise ConfigError("mpc: fallback.washout_frequency must be positive (Hz)")


@dataclass(frozen=True)
class LinearisationSettings(SettingsGroup):
    """When the cost is relinearised (``linearisation``).

    Attributes
    ----------
    yaw_step : float
        rad; on a platform that yaws with world-frame translations, the sensed force is
        linearised about the platform's current yaw (the translational accelerations rotated
        into the yawed body frame, :class:`~mpc_cueing.cueing.mpc.model.PredictionModel`),
        and relinearised when the yaw has moved this far since the last time (at most once
        every ``constraints.relinearise_every`` steps: a new ``P`` costs a
        refactorisation). 0 = never: the model about neutral mistakes world-frame motion for
        body-frame force once the platform has yawed.
    state_every : int
        steps; on a platform whose translations turn with its yaw (the rail-yaw rig: a cab on
        a rail on a yawing turret), the sensed motion is relinearised along the predicted
        motion every this many steps, so that the rail-turret coupling (``x psi''`` and
        ``2 x' psi'`` on the lateral force) is in the QP
        (:mod:`~mpc_cueing.cueing.mpc.relinearise`). 0 (the default) = never by count: on
        the rail-yaw rig the coupling moves the score by a fraction of a percent while each
        relinearisation costs a new ``P`` and a step several times the usual one, which
        puts the worst steps near the deadline (``benchmarks/README.md``); 10 is the
        interval that scores as well as more frequent updates.
    state_threshold : float
        Fraction of a limit; relinearise also once the state is this far from the predicted
        one. 0 (the default) = never by distance; with ``state_every`` 0 too, the model
        stays linearised at rest.
    """

    yaw_step: float = 0.05
    state_every: int = 0
    state_threshold: float = 0.0

    def _validate(self) -> None:
        if not is_number(self.yaw_step) or not 0 <= self.yaw_step < math.inf:
            raise ConfigError(f"mpc: linearisation.yaw_step must be a number >= 0 rad (0 = "
                              f"never relinearise), got {self.yaw_step!r}")
        if (isinstance(self.state_every, bool) or not isinstance(self.state_every, int)
                or self.state_every < 0):
            raise ConfigError(f"mpc: linearisation.state_every must be an integer >= 0 "
                              f"(steps; 0 = never by count), got {self.state_every!r}")
        if not is_number(self.state_threshold) or not 0 <= self.state_threshold < math.inf:
            raise ConfigError(f"mpc: linearisation.state_threshold must be a number >= 0 "
                              f"(fraction of a limit; 0 = never by distance), got "
                              f"{self.state_threshold!r}")


#: parameter-table name -> (field of MPCSettings, its group class), in the table's order
_GROUPS: dict[str, tuple[str, type[Any]]] = {
    "weights": ("weights", WeightSettings),
    "constraints": ("constraints", ConstraintSettings),
    "solver": ("solver", SolverSettings),
    "false_cue": ("false_cue", FalseCueSettings),
    "fallback": ("fallback", FallbackSettings),
    "linearisation": ("linearisation", LinearisationSettings),
    "predictor": ("predictor", PredictorSettings),
    "hold": ("hold", HoldSettings),
}
_HORIZON_KEYS = ("horizon", "n_blocks", "first_block")


@dataclass(frozen=True)
class MPCSettings:
    """Every setting of :class:`~mpc_cueing.cueing.mpc.controller.MPCCueing`.

    Attributes
    ----------
    horizon : HorizonSettings
        The horizon and its move blocks (the top-level ``horizon``, ``n_blocks`` and
        ``first_block`` parameters).
    weights : WeightSettings
        The cost's weights.
    constraints : ConstraintSettings
        The QP's constraint rows.
    solver : SolverSettings
        The backend and what is done with its answers.
    false_cue : FalseCueSettings
        The false-cue hinge.
    fallback : FallbackSettings
        The safe washout.
    linearisation : LinearisationSettings
        The cost's relinearisation about the platform's yaw.
    predictor : PredictorSettings
        The reference prediction over the horizon.
    hold : HoldSettings
        Held previews: their weights and prediction.
    """

    horizon: HorizonSettings = field(default_factory=HorizonSettings)
    weights: WeightSettings = field(default_factory=WeightSettings)
    constraints: ConstraintSettings = field(default_factory=ConstraintSettings)
    solver: SolverSettings = field(default_factory=SolverSettings)
    false_cue: FalseCueSettings = field(default_factory=FalseCueSettings)
    fallback: FallbackSettings = field(default_factory=FallbackSettings)
    linearisation: LinearisationSettings = field(default_factory=LinearisationSettings)
    predictor: PredictorSettings = field(default_factory=PredictorSettings)
    hold: HoldSettings = field(default_factory=HoldSettings)

    def __post_init__(self) -> None:
        for name, cls in [("horizon", HorizonSettings)] + list(_GROUPS.values()):
            if not isinstance(getattr(self, name), cls):
                raise ConfigError(f"mpc: settings.{name} must be a {cls.__name__}, got "
                                  f"{type(getattr(self, name)).__name__}")

    @classmethod
    def from_dict(cls, parameters: Mapping[str, Any] | None = None) -> MPCSettings:
        """The settings of a parameter table.

        Parameters
        ----------
        parameters : mapping, optional
            A (partial) parameter table, nested as :meth:`to_dict` gives it; missing keys take
            their defaults.

        Returns
        -------
        MPCSettings

        Raises
        ------
        ConfigError
            Naming the dotted key of an unknown parameter or of a bad value.
        """
        p = merge_parameters(_DEFAULT_TABLE, parameters)
        groups = {name: gcls(**p[key]) for key, (name, gcls) in _GROUPS.items()}
        return cls(horizon=HorizonSettings(**{k: p[k] for k in _HORIZON_KEYS}), **groups)

    def to_dict(self) -> dict[str, Any]:
        """The full parameter table of these settings.

        Returns
        -------
        dict
            Nested as :meth:`MPCCueing.default_parameters` is (sequences as lists).
        """
        out = self.horizon.to_dict()
        for key, (name, _) in _GROUPS.items():
            out[key] = getattr(self, name).to_dict()
        return out


_DEFAULT_TABLE = MPCSettings().to_dict()
