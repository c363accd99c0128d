"""Bounded parameter spaces the tuner searches, declared as data.

A space maps dotted parameter keys (``x.hp_omega``, ``tilt.lp_zeta``, ``weights.f_x``) to a
:class:`Bound`: ``(low, high)`` in SI, searched on a linear or a logarithmic axis (``log``, for
frequencies and weights spanning decades) or over integers (``int``, e.g. a horizon length).
Each entry may name the platform DOFs it needs (any of them): a platform without them has no use
for the parameter, so :func:`parameter_space` leaves it out and the optimiser does not waste a
dimension on it.

The optimiser works on the vector ``z``: one coordinate per key, the value itself (``lin``,
``int``) or its base-10 logarithm (``log``). :meth:`ParameterSpace.decode` turns ``z`` into the
nested parameter dict an algorithm takes (merged onto the space's base parameters);
:meth:`ParameterSpace.encode` does the reverse (clipped into the bounds), which is how an analytic
design (Capustiac et al., "Motion Cueing: From Design until Implementation") becomes the
optimiser's start.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

from ..cueing.base import ConfigError
from .axes import Bound, ParameterSpace, get_dotted, set_dotted

# the axes and the space type live in .axes; their names stay importable from here
__all__ = ["Bound", "ParameterSpace", "PARAMETER_SPACES", "HOLD_SPACES", "parameter_space",
           "get_dotted", "set_dotted", "NoParameterSpace"]


# ---------------------------------------------------------------------- the spaces
_T = ("x", "y", "z")


def _classical_space() -> dict[str, tuple[Any, ...]]:
    s: dict[str, tuple[Any, ...]] = {}
    for ax in _T:
        s[f"{ax}.scale"] = (0.05, 1.0, "lin", (ax,))
        s[f"{ax}.hp_omega"] = (0.3, 8.0, "log", (ax,))
        s[f"{ax}.hp_zeta"] = (0.5, 2.5, "lin", (ax,))
        s[f"{ax}.hp_omega_b"] = (0.0, 2.0, "lin", (ax,))
    s["tilt.scale"] = (0.0, 1.0, "lin", ("roll", "pitch"))
    s["tilt.lp_omega"] = (0.3, 10.0, "log", ("roll", "pitch"))
    s["tilt.lp_zeta"] = (0.5, 2.0, "lin", ("roll", "pitch"))
    s["tilt.rate_limit"] = (0.02, 0.3, "log", ("roll", "pitch"))
    for ax in ("roll", "pitch", "yaw"):
        s[f"{ax}.scale"] = (0.0, 1.0, "lin", (ax,))
        s[f"{ax}.hp_omega"] = (0.05, 5.0, "log", (ax,))
    return s


def _mpc_space() -> dict[str, tuple[Any, ...]]:
    """The MPC's cost weights (all on log axes; the QP is invariant to a common factor, so
    the perceived-error weight of ``f_x`` stays at its value and the rest are relative)."""
    s: dict[str, tuple[Any, ...]] = {}
    for j in range(1, 6):
        s[f"weights.perceived[{j}]"] = (0.1, 10.0, "log")
    s["weights.position"] = (1e-3, 1.0, "log")
    s["weights.velocity"] = (1e-3, 1.0, "log")
    s["weights.acceleration"] = (1e-4, 0.1, "log")
    return s


#: The platform DOFs that can cue each perceived channel (f_x, f_y, f_z, omega_x, omega_y,
#: omega_z): a translation, or the tilt that fakes its sustained part.
_CHANNEL_DOFS: tuple[tuple[str, ...], ...] = (("x", "pitch"), ("y", "roll"), ("z", "roll", "pitch"),
                                              ("roll",), ("pitch",), ("yaw",))


def _mpc_hold_space() -> dict[str, tuple[Any, ...]]:
    """The MPC's real-time (held-preview) space, searched when the tuning's preview is
    ``hold``.

    On a held preview the MPC solves its ``hold`` QP (``hold.*``), so the base perceived
    weights (``weights.perceived``) do not act there; what does: the hold QP's perceived
    weights relative to f_x's (log axes) and their decay over the horizon
    (``hold.perceived_decay_time``, 0 = none, s), the blend prediction's decay times
    (``hold.decay_time``, s, log axes) and the longitudinal low-pass that keeps a sustained
    braking force (``hold.lowpass_time[0]``, s), the washout and effort weights, the
    false-cue hinge (``false_cue.weight``, 0 = off), the constraints' margin
    (``constraints.margin``, a fraction of each limit: a held guess of the future makes the
    plan's actuator lengths, linearised, miss the real ones, and the safety layer clamps) and
    the roll- and pitch-rate bound (``constraints.tilt_rate_limit``, rad/s, log axis; 0 = none
    at the top of the axis, whose 1 rad/s is at or above every preset's own roll and pitch
    rate limits, so the top binds nothing either way): rows in the QP that bound tilt
    coordination's rotation, which the canals perceive as a false cue above their threshold,
    and which the C export carries, unlike the hinge. A channel's keys need a DOF that can
    cue it (:data:`_CHANNEL_DOFS`).
    """
    s: dict[str, Any] = {}
    for j in range(1, 6):
        s[f"hold.perceived[{j}]"] = (0.1, 10.0, "log", _CHANNEL_DOFS[j])
    s["weights.position"] = (1e-3, 1.0, "log")
    s["weights.velocity"] = (1e-3, 1.0, "log")
    s["weights.acceleration"] = (1e-4, 0.1, "log")
    for j in range(6):
        s[f"hold.perceived_decay_time[{j}]"] = (0.0, 2.0, "lin", _CHANNEL_DOFS[j])
    for j in range(6):
        s[f"hold.decay_time[{j}]"] = (0.05, 5.0, "log", _CHANNEL_DOFS[j])
    s["hold.lowpass_time[0]"] = (0.1, 10.0, "log", _CHANNEL_DOFS[0])
    s["false_cue.weight"] = (0.0, 40.0, "lin", ("roll", "pitch", "yaw"))
    s["constraints.margin"] = (0.005, 0.1, "log")
    s["constraints.tilt_rate_limit"] = Bound(0.02, 1.0, "log", ("roll", "pitch"), off=0.0)
    return s


def _rpz_space() -> dict[str, tuple[Any, ...]]:
    """Capustiac et al. roll/pitch/heave washout (``rpz-washout-001``)."""
    return {
        "heave.scale": (0.05, 1.0, "lin", ("z",)),
        "heave.hp_omega": (0.3, 8.0, "log", ("z",)),
        "heave.hp_zeta": (0.7, 3.0, "lin", ("z",)),
        "tilt.scale": (0.0, 1.0, "lin", ("roll", "pitch")),
        "tilt.lp_omega": (0.3, 10.0, "log", ("roll", "pitch")),
        "tilt.lp_zeta": (0.5, 2.0, "lin", ("roll", "pitch")),
        "roll.scale": (0.0, 1.0, "lin", ("roll",)),
        "roll.hp_omega": (0.05, 8.0, "log", ("roll",)),
        "pitch.scale": (0.0, 1.0, "lin", ("pitch",)),
        "pitch.hp_omega": (0.05, 8.0, "log", ("pitch",)),
    }


def _rail_yaw_space() -> dict[str, tuple[Any, ...]]:
    """Arioui et al. rail-and-yaw high-pass cueing (``rail-yaw-002``, eq. 22-23)."""
    return {
        "x.scale": (0.05, 1.0, "lin", ("x",)),
        "x.zeta": (0.7, 3.0, "lin", ("x",)),
        "x.omega_1": (0.1, 5.0, "log", ("x",)),
        "x.omega_2": (0.1, 5.0, "log", ("x",)),
        "yaw.scale": (0.0, 1.0, "lin", ("yaw",)),
        "yaw.zeta": (0.7, 3.0, "lin", ("yaw",)),
        "yaw.omega": (0.05, 5.0, "log", ("yaw",)),
    }


#: The default search spaces, per registered algorithm name (dotted key -> (low, high, scale,
#: DOFs needed)). ``tilt.angle_limit`` is not searched: it is the platform's tilt range (or the
#: algorithm's default); ``hp_omega_b`` on a linear axis from 0 (the 2nd-order washout) to
#: 2 rad/s.
PARAMETER_SPACES: dict[str, dict[str, tuple[Any, ...]]] = {
    "classical": _classical_space(),
    "mpc": _mpc_space(),
    "rpz-washout-001": _rpz_space(),
    "rail-yaw-002": _rail_yaw_space(),
}


#: Spaces that replace :data:`PARAMETER_SPACES`' entry when the tuning runs in the real-time
#: preview mode ``hold`` (:func:`parameter_space`'s ``preview``): the MPC's held-preview QP
#: has weights of its own.
HOLD_SPACES: dict[str, dict[str, Any]] = {"mpc": _mpc_hold_space()}


class NoParameterSpace(ConfigError, KeyError):
    """An algorithm without a declared parameter space: nothing to tune (a user's error on the
    command line, a KeyError for the mapping it looks up)."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ""


def parameter_space(algorithm: str, dofs: Iterable[str] | None = None,
                    base: Mapping[str, Any] | None = None,
                    overrides: Mapping[str, Any] | None = None,
                    preview: str | None = None) -> ParameterSpace:
    """The search space of a registered algorithm, restricted to a platform's DOFs.

    Parameters
    ----------
    algorithm : str
        A key of :data:`PARAMETER_SPACES`.
    dofs : iterable of str, optional
        The platform's DOFs (default: all six).
    base : dict, optional
        Parameters that are not searched.
    overrides : mapping, optional
        Replace or add bounds (dotted key -> bound spec); a value of ``None`` drops the key.
    preview : str, optional
        The harness preview mode the tuning runs in; ``"hold"`` takes the algorithm's
        :data:`HOLD_SPACES` entry when it has one (the MPC's held-preview weights).

    Returns
    -------
    ParameterSpace
        The space.

    Raises
    ------
    NoParameterSpace
        (a KeyError and a ConfigError) For an algorithm without a declared space.
    """
    try:
        spec = dict(HOLD_SPACES[algorithm] if preview == "hold" and algorithm in HOLD_SPACES
                    else PARAMETER_SPACES[algorithm])
    except KeyError:
        raise NoParameterSpace(f"no parameter space declared for algorithm {algorithm!r}; "
                               f"expected one of {', '.join(PARAMETER_SPACES)}, or pass a "
                               "ParameterSpace") from None
    for k, v in (overrides or {}).items():
        if v is None:
            spec.pop(k, None)
        else:
            spec[k] = v
    space = ParameterSpace(spec, dict(base or {}))
    if dofs is not None:
        space = space.restrict(dofs)
    return space
