"""The settings of the live loop (:class:`RuntimeOptions`, SI units, checked on construction) and
the counters it keeps of a session (:class:`Counters`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from .preview import LIVE_PREVIEW_MODES

# the counters are the loop's own bookkeeping, read through Runtime.summary()
__all__ = ["RuntimeOptions"]


@dataclass
class RuntimeOptions:
    """Settings of the loop (SI).

    Attributes
    ----------
    timeout_s : float
        Watchdog: no valid telemetry for this long parks the rig.
    buffer_s : float
        How far the playhead stays behind the newest sample at engagement (jitter buffer).
    fade_s : float
        Length of the fade-in.
    budget_s : float, optional
        The algorithm step's budget from the tick (default 0.7 dt); past it the loop applies
        the previous plan's next move (for an algorithm without a plan, the present motion
        one more step), or a brake if the platform could not stop inside its limits from
        that move (:func:`~mpc_cueing.runtime.worker.fallback_command`), and counts an
        overrun.
    reject_limit : int
        Consecutive rejected samples that park the rig.
    engage_after : int
        Valid samples in a row before engaging.
    park_fraction : float
        Share of the velocity and acceleration limits the park path uses.
    duration_s : float, optional
        End the run (parked) after this long.
    max_park_s : float
        A stop exits after this long parking even if the rig is not at neutral yet.
    status_interval_s : float, optional
        Status line period on stderr, s; None for none.
    actuator : str
        The platform's actuator model between the safe command and the achieved state
        (:meth:`~mpc_cueing.platforms.base.Platform.actuator_model`; ``ideal`` tracks the
        safe command exactly). With ``ideal`` the set-point's actuator lengths are those of
        the achieved state; otherwise the inverse kinematics of the safe pose.
    preview_mode : {"auto", "hold", "decay", "vehicle", "lap"}
        How a previewing algorithm's window is predicted: the harness's real-time modes
        (:class:`~mpc_cueing.runtime.preview.LivePreview`); ``auto`` chooses from the columns
        of the first valid telemetry.

    Raises
    ------
    ValueError
        If a time is negative, ``timeout_s`` is not positive, or ``reject_limit`` or
        ``engage_after`` is below 1.
    """

    timeout_s: float = 0.1
    buffer_s: float = 0.01
    fade_s: float = 1.0
    budget_s: float | None = None
    reject_limit: int = 10
    engage_after: int = 5
    park_fraction: float = 0.5
    duration_s: float | None = None
    max_park_s: float = 30.0
    status_interval_s: float | None = 1.0
    actuator: str = "ideal"
    preview_mode: str = "auto"

    def __post_init__(self) -> None:
        for name in ("timeout_s", "fade_s", "buffer_s"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        if self.timeout_s <= 0:
            raise ValueError(f"--timeout-ms must be positive, got {self.timeout_s * 1e3}")
        if self.reject_limit < 1 or self.engage_after < 1:
            raise ValueError("reject_limit and engage_after must be >= 1")
        if self.preview_mode not in LIVE_PREVIEW_MODES:
            raise ValueError(f"--preview: unknown mode {self.preview_mode!r}; expected one of "
                             f"{', '.join(LIVE_PREVIEW_MODES)}")


@dataclass
class Counters:
    cycles: int = 0
    misses: int = 0
    overruns: int = 0
    parks: int = 0
    engages: int = 0
    slips: int = 0
    reordered: int = 0
    held: int = 0
    send_errors: int = 0
    control: dict[str, int] = field(default_factory=dict)
    latency_ms: list[float] = field(default_factory=list)
    park_times_s: list[float] = field(default_factory=list)
