"""The checks every telemetry sample passes before the loop trusts it (:class:`InputGate`: order,
freshness, plausibility, the fade-in after a gap) and its resampling onto the control grid
(:class:`Resampler`).
"""

from __future__ import annotations

import math
from collections import deque
from typing import TYPE_CHECKING, Any

import numpy as np

from ..perception.base import REST
from ..signals import MAX_ANGULAR_VELOCITY, MAX_SPECIFIC_FORCE, Sample

if TYPE_CHECKING:  # annotations only: the telemetry module imports this one
    from .telemetry import Telemetry

#: Extras that are a place, not a motion: the fade-in leaves them as they are.
_UNFADED = frozenset({"lap_distance"})


# ---------------------------------------------------------------------- input checks
class InputGate:
    """Decides whether a parsed sample may be used, and counts the ones it refuses.

    A sample is rejected when a value is NaN or infinite, when it is physically implausible
    (above ``MAX_SPECIFIC_FORCE`` / ``MAX_ANGULAR_VELOCITY`` of :mod:`mpc_cueing.signals`,
    an attitude beyond pi), when its time is not after the last accepted sample's (a
    duplicate, or a clock that went backwards by more than ``reorder_window``), when it jumps
    from the last accepted one (a change of specific force above ``max_force_jump`` or of
    angular velocity above ``max_rate_jump``, a position that moved more than its velocity
    allows: a reset or a teleport of the game). A valid sample at most ``reorder_window``
    older than the last is ``"reordered"``: not a rejection; the loop slots it into the
    resampler if the playhead has not passed it yet, else counts it ``late``.

    Parameters
    ----------
    allow_large : bool
        Accept samples above the plausibility bounds (specific force and angular velocity).
    max_force_jump : float
        Largest change of any specific-force component from the last accepted sample,
        m/s^2.
    max_rate_jump : float
        Largest change of any angular-velocity component from the last accepted sample,
        rad/s.
    max_teleport : float
        Distance, m, a sample's world position may move beyond twice what the larger of the
        two samples' speeds allows in the time between them (OutSim only).
    reorder_window : float
        How far back in time, s, a sample may be and still count as reordered rather than
        rejected as ``backwards``.

    Attributes
    ----------
    counts : dict
        Rejections by reason.
    consecutive : int
        Rejections since the last accepted sample (the loop parks when it grows).
    accepted : int
        Samples accepted so far.
    """

    def __init__(self, allow_large: bool = False, max_force_jump: float = 60.0,
                 max_rate_jump: float = 8.0, max_teleport: float = 5.0,
                 reorder_window: float = 0.1) -> None:
        self.reorder_window = reorder_window
        self.allow_large = allow_large
        self.max_force_jump = max_force_jump
        self.max_rate_jump = max_rate_jump
        self.max_teleport = max_teleport
        self.counts: dict[str, int] = {}
        self.accepted = 0
        self.consecutive = 0
        self.last: Telemetry | None = None

    def resync(self) -> None:
        """Forget the last sample: the next valid one starts a new time base (after a park)."""
        self.last = None
        self.consecutive = 0

    def reject(self, reason: str) -> str:
        """Count a rejection (also those the loop makes itself: garbage, missing columns).

        Parameters
        ----------
        reason : str
            The reason's name, the key it is counted under in ``counts``.

        Returns
        -------
        str
            ``reason``, so a check can ``return self.reject(...)``.
        """
        self.counts[reason] = self.counts.get(reason, 0) + 1
        self.consecutive += 1
        return reason

    @property
    def rejected(self) -> int:
        """All rejections so far."""
        return sum(self.counts.values())

    def check(self, s: Telemetry) -> str | None:
        """Check a parsed sample against the rules of the class docstring.

        Parameters
        ----------
        s : Telemetry
            The sample.

        Returns
        -------
        str or None
            None if the sample is accepted (it becomes the last sample); ``"reordered"`` for
            a valid sample a little older than the last (not counted as a rejection); else
            the rejection's reason (``nonfinite``, ``implausible``, ``duplicate``,
            ``backwards``, ``jump``, ``teleport``), which is counted.
        """
        values = [s.t, *s.reference.tolist()]
        for v in s.extras.values():
            values.extend(np.atleast_1d(np.asarray(v, float)).tolist())
        if s.position is not None:
            values.extend(s.position.tolist())
        if not all(math.isfinite(v) for v in values):
            return self.reject("nonfinite")
        f, w = s.reference[:3], s.reference[3:]
        if not self.allow_large and (float(np.max(np.abs(f))) > MAX_SPECIFIC_FORCE
                                     or float(np.max(np.abs(w))) > MAX_ANGULAR_VELOCITY):
            return self.reject("implausible")
        att = s.extras.get("attitude")
        if att is not None and float(np.max(np.abs(att))) > math.pi + 1e-6:
            return self.reject("implausible")
        last = self.last
        if last is not None:
            if s.t == last.t:
                return self.reject("duplicate")
            if s.t < last.t - self.reorder_window:
                return self.reject("backwards")
            if (float(np.max(np.abs(f - last.reference[:3]))) > self.max_force_jump
                    or float(np.max(np.abs(w - last.reference[3:]))) > self.max_rate_jump):
                return self.reject("jump")
            if s.position is not None and last.position is not None:
                vmax = max(float(np.linalg.norm(s.velocity if s.velocity is not None else 0)),
                           float(np.linalg.norm(last.velocity
                                                if last.velocity is not None else 0)))
                moved = float(np.linalg.norm(s.position - last.position))
                if moved > vmax * abs(s.t - last.t) * 2.0 + self.max_teleport:
                    return self.reject("teleport")
            if s.t < last.t:
                return "reordered"
        self.last = s
        self.accepted += 1
        self.consecutive = 0
        return None


# ---------------------------------------------------------------------- resampling
class Resampler:
    """The accepted samples of the last second or so, read at the loop's playhead time.

    Between two samples the reference is interpolated linearly (extras too); past the newest
    the newest is held. The loop's playhead moves by exactly ``dt`` per step, so telemetry at
    the loop's own rate is read sample for sample, whatever the packets' jitter (up to the
    loop's buffer delay).

    Parameters
    ----------
    keep : int
        Samples held; the oldest is dropped past it.
    """

    def __init__(self, keep: int = 256) -> None:
        self._buf: deque[Telemetry] = deque(maxlen=keep)

    def clear(self) -> None:
        """Drop every sample held (a new time base)."""
        self._buf.clear()

    def push(self, s: Telemetry) -> None:
        """Add an accepted sample at the newest end.

        Parameters
        ----------
        s : Telemetry
            The sample; its time must be after every sample held (the gate ensures it).
        """
        self._buf.append(s)

    def insert(self, s: Telemetry, after: float) -> bool:
        """Slot in a sample that arrived out of order, in time order.

        Parameters
        ----------
        s : Telemetry
            The sample, older than the newest held.
        after : float
            The playhead, s: a sample at or before it is refused, since what was read is
            never rewritten.

        Returns
        -------
        bool
            True if inserted; False if nothing is held, or its time is not after ``after``,
            not before the newest, or already held.
        """
        buf = self._buf
        if s.t <= after or not buf or s.t >= buf[-1].t:
            return False
        i = len(buf) - 1
        while i > 0 and buf[i - 1].t > s.t:
            i -= 1
        if i > 0 and buf[i - 1].t == s.t:
            return False
        if buf.maxlen is not None and len(buf) == buf.maxlen:
            buf.popleft()
            i -= 1
            if i < 0:
                return False
        buf.insert(i, s)
        return True

    @property
    def newest(self) -> Telemetry | None:
        """The newest sample held, or None."""
        return self._buf[-1] if self._buf else None

    def __len__(self) -> int:
        return len(self._buf)

    def at(self, t: float) -> tuple[np.ndarray, dict[str, Any], str, Telemetry]:
        """The telemetry at a playhead time, interpolated linearly between samples.

        Parameters
        ----------
        t : float
            The playhead, s (the source's time base); within a nanosecond of a sample it
            reads that sample.

        Returns
        -------
        reference : ndarray, shape (6,)
            Specific force (m/s^2) and angular velocity (rad/s) at ``t``.
        extras : dict
            The optional columns at ``t`` (those both neighbours carry, when interpolated).
        how : str
            ``exact``, ``interp``, ``held`` (past the newest: the newest) or ``early``
            (before the oldest: the oldest).
        source : Telemetry
            The newest sample the value depends on (its arrival dates the value for the
            latency).

        Raises
        ------
        LookupError
            If no sample is held.
        """
        buf = self._buf
        if not buf:
            raise LookupError("no telemetry")
        # a playhead within a nanosecond of a sample reads that sample (t0 + n dt and the
        # source's own k dt differ by rounding)
        for i in range(len(buf) - 1, max(len(buf) - 8, -1), -1):
            s = buf[i]
            if abs(s.t - t) <= 1e-9:
                return s.reference.copy(), dict(s.extras), "exact", buf[-1]
        newest = buf[-1]
        if t >= newest.t:
            return newest.reference.copy(), dict(newest.extras), (
                "exact" if t == newest.t else "held"), newest
        if t <= buf[0].t:
            first = buf[0]
            return first.reference.copy(), dict(first.extras), (
                "exact" if t == first.t else "early"), first
        # the playhead is near the newest end: search from there
        i = len(buf) - 1
        while buf[i - 1].t > t:
            i -= 1
        a, b = buf[i - 1], buf[i]
        if t == a.t:
            return a.reference.copy(), dict(a.extras), "exact", b
        w = (t - a.t) / (b.t - a.t)
        ref = a.reference + w * (b.reference - a.reference)
        extras = {}
        for k, va in a.extras.items():
            if k in b.extras:
                extras[k] = np.asarray(va, float) + w * (np.asarray(b.extras[k], float)
                                                         - np.asarray(va, float))
                if np.ndim(extras[k]) == 0:
                    extras[k] = float(extras[k])
        return ref, extras, "interp", b


def faded_sample(k: int, t: float, reference: np.ndarray, extras: dict[str, Any],
                 alpha: float) -> Sample:
    """The sample the algorithm is fed: ``REST + alpha (reference - REST)`` and the extras
    scaled by ``alpha`` (their rest is zero), so that engaging is a smooth start from rest;
    but ``lap_distance``, where the car is on the lap (not a motion), as it is.

    Parameters
    ----------
    k : int
        The step's index.
    t : float
        Its time, s.
    reference : ndarray, shape (6,)
        The telemetry's specific force (m/s^2, with gravity) and angular velocity (rad/s),
        body frame at the head.
    extras : dict
        Its optional columns by key (:data:`~mpc_cueing.constants.OPTIONAL_COLUMNS`).
    alpha : float
        The fade-in weight, 0 (rest) to 1 (the telemetry as it is).
    """
    ref = REST + alpha * (np.asarray(reference, float) - REST)
    ex: dict[str, Any] = {}
    for key, v in extras.items():
        a = np.asarray(v, float) * (1.0 if key in _UNFADED else alpha)
        ex[key] = float(a) if a.ndim == 0 else a
    return Sample(k=k, t=t, f=ref[:3].copy(), omega=ref[3:].copy(), extras=ex)
