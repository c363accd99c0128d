"""The filter design of Capustiac et al., "Motion Cueing: From Design until Implementation"
(eq. 3-5): each filter of the roll/pitch/heave washout from the platform's workspace and the
perception thresholds of its Table 2 (:func:`design_filters`), and the earlier single-channel
heave design (:func:`design_washout_filter`). The washout itself is
:class:`mpc_cueing.cueing.papers.rpz_washout.RPZWashout`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ...constants import G
from ...platforms.base import Platform
from ..filters import (
    overdamped_peak,
    translational_washout,
)

#: Capustiac et al. Table 2 (after Meiry): heave 0.01 g, roll 3 deg/s, pitch 3.6 deg/s.
HEAVE_THRESHOLD = 0.01 * G
ROLL_RATE_THRESHOLD = math.radians(3.0)
PITCH_RATE_THRESHOLD = math.radians(3.6)

#: Heave "velocity threshold" of eq. 4. Table 2 gives none (the otoliths sense no linear
#: velocity); 0.1 m/s, a tenth of the paper's actuator speed (1 m/s), bounds the speed of the
#: washout return instead. A documented choice, not the paper's number.
HEAVE_VELOCITY_THRESHOLD = 0.1

#: The design step for heave: a vertical specific-force step of 1 m/s^2 (about 0.1 g, the
#: size of sustained vertical cues in road driving).
HEAVE_DESIGN_STEP = 1.0


@dataclass(frozen=True)
class FilterDesign:
    """The result of :func:`design_washout_filter`.

    Attributes
    ----------
    scale : float
        ``k`` of eq. 3.
    omega_n : float
        Natural frequency, rad/s.
    zeta : float
        Damping (>= 1).
    xi : float
        Eq. 5 (the peak of the impulse response of ``1 / (s^2 + 2 zeta s + 1)``).
    step : float
        Design step amplitude (input unit, e.g. m/s^2).
    w_max, v_t, a_t : float
        The limits and thresholds designed for.
    margin : float
        The fraction of ``w_max`` the design step may use.
    bound : str
        Which constraint set the frequency: ``workspace`` or ``thresholds`` (they meet at the
        optimum unless the scale hit ``k_max``).
    constraints : dict
        The three eq. 4 products ``k xi w``, ``k xi^2 w^2``, ``k xi^3 w^3`` with their bounds.
    """

    scale: float
    omega_n: float
    zeta: float
    xi: float
    step: float
    w_max: float
    v_t: float
    a_t: float
    margin: float
    bound: str
    constraints: dict[str, tuple[float, float]] = field(default_factory=dict)

    @property
    def settled_excursion(self) -> float:
        """``k * step / omega_n^2``: where the design step settles (and its peak, zeta >= 1)."""
        return self.scale * self.step / self.omega_n ** 2


def design_washout_filter(w_max: float, v_t: float, a_t: float, *, zeta: float = 2.0,
                          step: float = 1.0, margin: float = 0.98,
                          k_max: float = 1.0) -> FilterDesign:
    """The washout filter of Capustiac et al. eq. 3-5 from workspace and perception thresholds.

    The filter (eq. 3) is ``x / a = k / (s^2 + 2 zeta w s + w^2)``: vehicle acceleration in,
    platform displacement out (the double-integrated, scaled 2nd-order high-pass).

    Reading of the paper (its symbols are partly lost; see SEEDS.md):

    * eq. 4, ``k xi w < W_max``, ``k xi^2 w^2 < v_t``, ``k xi^3 w^3 < a_t``, with ``xi`` of
      eq. 5 (:func:`~mpc_cueing.cueing.filters.overdamped_peak`), bounds the washout
      frequency from above for a given scale: ``w <= w_thr(k)``, the largest ``w`` meeting
      all three (a faster washout returns the platform perceptibly);
    * the workspace bounds it from below: the design step ``a = step`` settles at
      ``k step / w^2`` (monotonically, ``zeta >= 1``), which must stay within
      ``margin * W_max``: ``w >= w_ws(k) = sqrt(k step / (margin W_max))``;
    * ``w_ws`` grows and ``w_thr`` falls with ``k``: the design is the largest ``k <= k_max``
      where they meet, with ``w = w_ws(k)`` (the least washout that fits the workspace).

    Parameters
    ----------
    w_max : float
        Platform excursion allowed to this channel, m (or rad).
    v_t, a_t : float
        Velocity and acceleration thresholds, m/s and m/s^2 (or rad/s, rad/s^2).
    zeta : float
        Damping, >= 1 (eq. 5 is for an over-damped filter; 2 in Capustiac et al. and Arioui et al.).
    step : float
        Design step amplitude, m/s^2 (> 0).
    margin : float
        Fraction of ``w_max`` the design step may use, in (0, 1].
    k_max : float
        Largest scale (1: never amplify).

    Returns
    -------
    FilterDesign

    Raises
    ------
    ValueError
        For non-positive limits, thresholds or step, or ``zeta < 1``.
    """
    for name, v in (("w_max", w_max), ("v_t", v_t), ("a_t", a_t), ("step", step),
                    ("k_max", k_max)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ValueError(f"design_washout_filter: {name} must be positive and finite, "
                             f"got {v!r}")
    if not 0 < margin <= 1:
        raise ValueError(f"design_washout_filter: margin must be in (0, 1], got {margin!r}")
    xi = overdamped_peak(zeta)

    def w_thr(k: float) -> float:
        return min(w_max / (k * xi), math.sqrt(v_t / k) / xi, (a_t / k) ** (1.0 / 3.0) / xi)

    def w_ws(k: float) -> float:
        return math.sqrt(k * step / (margin * w_max))

    if w_ws(k_max) <= w_thr(k_max):
        k, bound = k_max, "workspace"
    else:
        lo, hi = 0.0, k_max
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if mid > 0 and w_ws(mid) <= w_thr(mid):
                lo = mid
            else:
                hi = mid
        k, bound = lo, "thresholds"
    w = w_ws(k)
    cons = {"position": (k * xi * w, w_max), "velocity": (k * xi ** 2 * w ** 2, v_t),
            "acceleration": (k * xi ** 3 * w ** 3, a_t)}
    return FilterDesign(scale=k, omega_n=w, zeta=float(zeta), xi=xi, step=float(step),
                        w_max=float(w_max), v_t=float(v_t), a_t=float(a_t),
                        margin=float(margin), bound=bound, constraints=cons)


def simulate_design_step(design: FilterDesign, dt: float = 0.01,
                         duration: float | None = None) -> np.ndarray:
    """Simulate the design step through the designed filter (exact ZOH at ``dt``).

    Parameters
    ----------
    design : FilterDesign
        The design (:func:`design_washout_filter`).
    dt : float
        Sample time, s.
    duration : float, optional
        Length of the run, s.

    Returns
    -------
    ndarray, shape (N, 3)
        Displacement, velocity and acceleration of the platform, from rest, for a step of
        ``design.step`` at t = 0; ``duration`` defaults to 10 time constants of the slow pole.
    """
    f = translational_washout(design.scale, design.omega_n, design.zeta, 0.0, dt, "design")
    if duration is None:
        z, w = design.zeta, design.omega_n
        slow = w * (z - math.sqrt(max(z * z - 1.0, 0.0))) if z > 1 else w
        duration = 10.0 / slow
    n = int(math.ceil(duration / dt)) + 1
    return f.simulate(np.full(n, design.step), u0=0.0)


# ---------------------------------------------------------------------- eq. 3-5, every filter
@dataclass(frozen=True)
class ChannelDesign:
    """One filter designed by Capustiac et al. eq. 3-5 (:func:`design_channel`).

    The filter is the second-order block of eq. 3 with ``k`` its scaling factor (the paper's
    word): the low-pass ``k w^2 / (s^2 + 2 zeta w s + w^2)`` (tilt) and the high-pass
    ``k s^2 / (s^2 + 2 zeta w s + w^2)`` (roll and pitch rates, heave). Reading ``k`` as the
    static (low-pass) or high-frequency (high-pass) gain, the printed numerator ``k`` stands for
    ``k w^2``; under it the first line of eq. 4, ``k xi w``, is exactly the peak of the
    low-pass's impulse response (``xi`` the peak of ``1 / (s^2 + 2 zeta s + 1)``'s).

    Attributes
    ----------
    scale, omega_n, zeta, xi : float
        ``k``, natural frequency (rad/s), damping and eq. 5's ``xi``.
    w_max, v_t, a_t : float or None
        The workspace and the velocity and acceleration thresholds designed for (None: the
        paper gives no number for this channel).
    binding : tuple of str
        The eq. 4 constraints met with equality (``position``, ``velocity``,
        ``acceleration``): two at the corner, one where the scale hit ``k_max``.
    products : dict
        Each eq. 4 product ``k xi^n w^n`` with its bound (None where none is given).
    """

    scale: float
    omega_n: float
    zeta: float
    xi: float
    w_max: float | None
    v_t: float | None
    a_t: float | None
    binding: tuple[str, ...]
    products: dict[str, tuple[float, float | None]] = field(default_factory=dict)


def design_channel(w_max: float | None, v_t: float | None = None, a_t: float | None = None,
                   *, zeta: float = 2.0, k_max: float = 1.0) -> ChannelDesign:
    """``k`` and ``w_n`` of one filter from Capustiac et al. eq. 4-5.

    Eq. 4 asks ``k r < W_max``, ``k r^2 < v_t``, ``k r^3 < a_t`` with ``r = xi w_n`` (units:
    those of the channel's output per unit input, SI: rad for roll and pitch, m for heave).
    For a given ``r`` the largest admissible ``k`` is the smallest of the bounds, and for
    small ``r`` that is the lowest-order one (``W_max`` when given). The design is the fastest
    filter (largest ``r``) that still uses that bound in full, the first corner where another
    bound meets it: ``r = min(v_t / W_max, sqrt(a_t / W_max))`` (``a_t / v_t`` without
    ``W_max``), ``k = W_max / r``; two constraints bind, the third holds. Where that ``k``
    exceeds ``k_max`` (a large workspace against small thresholds: the corner would amplify
    the vehicle's motion), ``k = k_max`` and ``r`` is the largest that meets every bound. A
    channel for which the paper gives only two of the three numbers is designed on those two
    (the third is reported, not invented).

    Parameters
    ----------
    w_max, v_t, a_t : float or None
        Workspace, velocity and acceleration thresholds (> 0, or None when not given; at
        least two are needed).
    zeta : float
        Damping, > 1 (eq. 5 is the over-damped peak; 2 in Capustiac et al. and Arioui et al.).
    k_max : float
        Largest scale (1: never amplify), > 0.

    Raises
    ------
    ValueError
        For fewer than two bounds, a non-positive bound or ``k_max``, or ``zeta <= 1``.
    """
    bounds = {"position": w_max, "velocity": v_t, "acceleration": a_t}
    for name, v in bounds.items():
        if v is not None and not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ValueError(f"design_channel: the {name} bound must be positive and finite "
                             f"(or None), got {v!r}")
    given = {k: float(v) for k, v in bounds.items() if v is not None}
    if len(given) < 2:
        raise ValueError("design_channel: eq. 4 needs at least two of w_max, v_t, a_t to fix "
                         f"k and w_n, got {sorted(given) or 'none'}")
    if not (isinstance(zeta, (int, float)) and zeta > 1):
        raise ValueError(f"design_channel: zeta must be > 1 (eq. 5), got {zeta!r}")
    xi = overdamped_peak(zeta)
    n = {"position": 1, "velocity": 2, "acceleration": 3}
    # for small r the lowest-order bound is the tightest; the design is the first r where
    # another bound meets it: k r^na = A and k r^nb = B  =>  r = (B / A)^(1 / (nb - na))
    names = list(given)
    first = names[0]
    r = min((given[b] / given[first]) ** (1.0 / (n[b] - n[first])) for b in names[1:])
    k = min(given[c] / r ** n[c] for c in given)
    if not (isinstance(k_max, (int, float)) and math.isfinite(k_max) and k_max > 0):
        raise ValueError(f"design_channel: k_max must be positive and finite, got {k_max!r}")
    if k > k_max:
        k = float(k_max)
        r = min((given[c] / k) ** (1.0 / n[c]) for c in given)
    prods = {c: (k * r ** n[c], bounds[c]) for c in n}
    binding = tuple(c for c in given if abs(prods[c][0] - given[c]) <= 1e-9 * given[c])
    return ChannelDesign(scale=float(k), omega_n=float(r / xi), zeta=float(zeta), xi=xi,
                         w_max=None if w_max is None else float(w_max),
                         v_t=None if v_t is None else float(v_t),
                         a_t=None if a_t is None else float(a_t),
                         binding=binding, products=prods)


#: Capustiac et al. Table 2 (Meiry's thresholds) as :func:`design_filters` takes them, SI.
TABLE_2: dict[str, float] = {"roll_rate": ROLL_RATE_THRESHOLD,
                             "pitch_rate": PITCH_RATE_THRESHOLD,
                             "heave_acceleration": HEAVE_THRESHOLD}

#: Capustiac et al. sec. 3: roll and pitch +-7 deg, heave +-0.175 m, actuators 1 m/s.
LIMITS_001: dict[str, float] = {"roll": math.radians(7.0), "pitch": math.radians(7.0),
                                "z": 0.175, "z_velocity": 1.0}


@dataclass(frozen=True)
class FilterSet:
    """Every filter of Capustiac et al. Fig. 3, designed by eq. 3-5 (:func:`design_filters`).

    Attributes
    ----------
    tilt_roll, tilt_pitch : ChannelDesign
        The tilt low-passes of the lateral and the longitudinal specific force (workspace the
        roll/pitch half-range, velocity threshold Table 2's roll/pitch rate).
    roll, pitch : ChannelDesign
        The high-passes of the roll and pitch rates (same bounds: the same design).
    heave : ChannelDesign
        The heave high-pass (workspace the z half-range, acceleration threshold Table 2's
        0.01 g; the paper gives no heave velocity threshold).
    heave_rate_limit : float
        The heave rate limiter, m/s: the actuators' speed (1 m/s in the paper), the only
        vertical rate the paper gives.
    tilt_rate_limits : tuple of float
        Roll and pitch tilt rate limits, rad/s: Table 2's thresholds.
    angle_limit : float
        Tilt angle limit, rad: the smaller roll/pitch half-range.
    """

    tilt_roll: ChannelDesign
    tilt_pitch: ChannelDesign
    roll: ChannelDesign
    pitch: ChannelDesign
    heave: ChannelDesign
    heave_rate_limit: float
    tilt_rate_limits: tuple[float, float]
    angle_limit: float

    def parameters(self) -> dict[str, Any]:
        """The :class:`RPZWashout` parameters of this design. Its tilt block is shared by the
        two axes: it takes the tighter (slower) of the two tilt designs, which keeps both
        under their thresholds."""
        tilt = min((self.tilt_roll, self.tilt_pitch), key=lambda d: d.omega_n)
        return {
            "heave": {"scale": self.heave.scale, "hp_omega": self.heave.omega_n,
                      "hp_zeta": self.heave.zeta, "rate_limit": self.heave_rate_limit},
            "tilt": {"scale": tilt.scale, "lp_omega": tilt.omega_n, "lp_zeta": tilt.zeta,
                     "roll_rate_limit": self.tilt_rate_limits[0],
                     "pitch_rate_limit": self.tilt_rate_limits[1],
                     "angle_limit": self.angle_limit},
            "roll": {"scale": self.roll.scale, "hp_omega": self.roll.omega_n,
                     "hp_zeta": self.roll.zeta},
            "pitch": {"scale": self.pitch.scale, "hp_omega": self.pitch.omega_n,
                      "hp_zeta": self.pitch.zeta},
        }


def design_filters(limits: Platform | Mapping[str, float] | None = None,
                   thresholds: Mapping[str, float] | None = None, *,
                   zeta: float = 2.0, k_max: float = 1.0) -> FilterSet:
    """Design every filter of Capustiac et al. Fig. 3 from a workspace and perception thresholds.

    Parameters
    ----------
    limits : Platform or mapping, optional
        A platform (its roll, pitch and z half-ranges and z velocity limit), or a mapping with
        ``roll``, ``pitch`` (rad), ``z`` (m) half-ranges and ``z_velocity`` (m/s); missing
        keys take :data:`LIMITS_001` (the paper's: 7 deg, 0.175 m, 1 m/s).
    thresholds : mapping, optional
        ``roll_rate``, ``pitch_rate`` (rad/s) and ``heave_acceleration`` (m/s^2); missing keys
        take :data:`TABLE_2`.
    zeta : float
        Damping of every filter (> 1).
    k_max : float
        Largest scale of any filter (1: never amplify; :func:`design_channel`).

    Returns
    -------
    FilterSet

    Raises
    ------
    ValueError
        For an unknown key or a non-positive value (naming it).
    """
    lim = dict(LIMITS_001)
    if isinstance(limits, Platform):
        mask = limits.dof_mask
        for key, j in (("z", 2), ("roll", 3), ("pitch", 4)):
            h = limits.half_range(j)
            if mask[j] and math.isfinite(h) and h > 0:
                lim[key] = h
        vz = float(limits.limits.velocity[2])
        if mask[2] and math.isfinite(vz) and vz > 0:
            lim["z_velocity"] = vz
    elif limits is not None:
        unknown = sorted(set(limits) - set(LIMITS_001))
        if unknown:
            raise ValueError(f"design_filters: unknown limit(s) {unknown}; expected "
                             f"{sorted(LIMITS_001)}")
        lim.update({k: float(v) for k, v in limits.items()})
    thr = dict(TABLE_2)
    if thresholds is not None:
        unknown = sorted(set(thresholds) - set(TABLE_2))
        if unknown:
            raise ValueError(f"design_filters: unknown threshold(s) {unknown}; expected "
                             f"{sorted(TABLE_2)}")
        thr.update({k: float(v) for k, v in thresholds.items()})
    for name, v in (*lim.items(), *thr.items()):
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"design_filters: {name} must be positive and finite, got {v!r}")
    rd = design_channel(lim["roll"], thr["roll_rate"], zeta=zeta, k_max=k_max)
    pd = design_channel(lim["pitch"], thr["pitch_rate"], zeta=zeta, k_max=k_max)
    hd = design_channel(lim["z"], None, thr["heave_acceleration"], zeta=zeta, k_max=k_max)
    return FilterSet(tilt_roll=rd, tilt_pitch=pd, roll=rd, pitch=pd, heave=hd,
                     heave_rate_limit=lim["z_velocity"],
                     tilt_rate_limits=(thr["roll_rate"], thr["pitch_rate"]),
                     angle_limit=min(lim["roll"], lim["pitch"]))
