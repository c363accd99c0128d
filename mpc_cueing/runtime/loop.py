"""The clocked loop of ``mpc-cueing run``: telemetry in, one harness step per tick of a
monotonic clock at the platform's rate, a set-point out, a record row, and the safety states.

States: ``parked`` (at neutral, sending neutral) -> ``engaging`` (the fade-in: the algorithm
is fed ``REST + w (telemetry - REST)`` with a smoothstep weight ``w`` rising from 0 to 1) ->
``running`` -> ``parking`` (the park path of :class:`~mpc_cueing.runtime.park.ParkPath`
through the safety projection) -> ``parked``. The loop parks when no valid telemetry has
arrived for ``timeout_s`` (the watchdog), when ``reject_limit`` samples in a row were
rejected, on the ``park`` and ``stop`` commands (control socket, SIGINT, SIGTERM), at the end
of ``--duration`` and when the algorithm raises. It engages again by itself after a
watchdog or rejection park once valid telemetry is back; after a ``park`` command only on
``engage``; ``stop`` exits once parked.

Telemetry time is read at a playhead that moves by exactly ``dt`` per step, ``buffer_s``
behind the newest sample when it engages (a jitter buffer): samples at the loop's rate are
used one for one, late ones are held, off-rate ones interpolated. When the source's clock
runs ahead of the loop's the playhead slips forward (an event).
"""

from __future__ import annotations

import gc
import math
import selectors
import signal
import sys
import threading
import time
from typing import Any

import numpy as np

from .._threads import single_threaded_blas
from ..constants import OPTIONAL_COLUMNS
from ..cueing.base import CueingAlgorithm
from ..perception.base import REST
from ..platforms.base import Platform, PlatformCommand, PlatformState
from .options import Counters, RuntimeOptions
from .park import ParkPath, fade_weight
from .preview import LivePreview
from .record import Recorder
from .setpoints import encode_setpoint
from .telemetry import InputGate, Resampler, TelemetryFormatError, TelemetryParser, faded_sample
from .transport import CONTROL_COMMANDS, SerialSender, UdpReceiver, UdpSender
from .worker import Plan, StepWorker, fallback_command, platform_step

__all__ = ["RuntimeOptions", "Runtime", "PARKED", "ENGAGING", "RUNNING", "PARKING"]


PARKED, ENGAGING, RUNNING, PARKING = "parked", "engaging", "running", "parking"


class Runtime:
    """One live session: ``run()`` returns its summary when stopped.

    Parameters
    ----------
    algorithm : CueingAlgorithm
        Built for ``platform`` at the loop's step ``algorithm.dt``.
    platform : Platform
        The rig; its safety projection bounds every command, and its actuator model
        (``options.actuator``) turns the safe command into the achieved state.
    receiver : UdpReceiver
        Telemetry in.
    parser : TelemetryParser
        Decodes the telemetry datagrams (its format) into samples in the toolkit's frames.
    sender : UdpSender or SerialSender
        Set-points out.
    send_format : str
        One of :data:`~mpc_cueing.runtime.setpoints.SETPOINT_FORMATS`.
    recorder : Recorder, optional
        Writes one CSV row per cycle; closed when the run ends.
    control : UdpReceiver, optional
        The local control socket.
    options : RuntimeOptions, optional
        The loop's settings (default :class:`RuntimeOptions`).
    gate : InputGate, optional
        The input checks (default an :class:`~mpc_cueing.runtime.telemetry.InputGate` with
        its defaults).

    Raises
    ------
    ValueError
        If ``send_format`` is not a set-point format.
    PlatformError
        If ``options.actuator`` is not one of the platform's actuator models.
    """

    def __init__(self, algorithm: CueingAlgorithm, platform: Platform, receiver: UdpReceiver,
                 parser: TelemetryParser, sender: UdpSender | SerialSender, send_format: str,
                 recorder: Recorder | None = None, control: UdpReceiver | None = None,
                 options: RuntimeOptions | None = None, gate: InputGate | None = None) -> None:
        self.algorithm, self.platform = algorithm, platform
        self.dt = float(algorithm.dt)
        self.receiver, self.parser, self.sender = receiver, parser, sender
        self.send_format = send_format
        encode_setpoint(send_format, 0, 0.0, np.zeros(6), np.zeros(platform.n_actuators))
        self.recorder, self.control = recorder, control
        self.opt = options or RuntimeOptions()
        self.budget = self.opt.budget_s if self.opt.budget_s is not None else 0.7 * self.dt
        self.gate = gate or InputGate()
        self.buffer = Resampler()
        self.park = ParkPath(platform, self.dt, self.opt.park_fraction)
        self.model = platform.actuator_model(self.opt.actuator)
        self.n_preview = int(algorithm.preview_samples)
        if self.n_preview:
            algorithm.set_preview_guessed(True)  # (live: no future is known)
        self.requires = tuple(algorithm.requires)
        self.preview = LivePreview(self.opt.preview_mode, self.dt, self.n_preview)
        #: the optional columns of the session (fed, recorded): those of the first valid
        #: sample, and what the algorithm requires
        self.columns: tuple[str, ...] | None = None
        self.count = Counters()
        self.state_name = PARKED
        self.error: BaseException | None = None
        self._requests: list[str] = []
        self._lock = threading.Lock()
        self._hold_park = False
        self._stopping = False
        self._signalled = False
        self._playhead = math.inf  # the telemetry time last read; inf while parked
        self._preview_said = False

    # ------------------------------------------------------------------ commands
    def request(self, command: str) -> None:
        """Ask the loop for ``park``, ``engage`` or ``stop``; it acts on it at its next tick.

        Safe to call from another thread.

        Parameters
        ----------
        command : {"park", "engage", "stop"}
            One of :data:`~mpc_cueing.runtime.transport.CONTROL_COMMANDS`.

        Raises
        ------
        ValueError
            If ``command`` is not one of them.
        """
        if command not in CONTROL_COMMANDS:
            raise ValueError(f"unknown command {command!r}; expected one of "
                             f"{', '.join(CONTROL_COMMANDS)}")
        with self._lock:
            self._requests.append(command)

    def _on_signal(self, signum: int, frame: Any) -> None:
        # a handler runs between two bytecodes of the main thread, maybe while it holds
        # the request lock: set a flag, take no lock
        self._signalled = True

    def _take_requests(self) -> list[str]:
        with self._lock:
            out, self._requests = self._requests, []
        if self._signalled:
            self._signalled = False
            out.append("stop")
        return out

    # ------------------------------------------------------------------ input
    def _ingest(self, now: float) -> None:
        for data in self.receiver.read_all():
            try:
                samples = self.parser.parse(data, now)
            except TelemetryFormatError:
                self.gate.reject("garbage")
                continue
            for s in samples:
                if any(r not in s.extras for r in self.requires):
                    self.gate.reject("missing")
                    continue
                why = self.gate.check(s)
                if why is None:
                    self.buffer.push(s)
                elif why == "reordered":
                    if self.buffer.insert(s, self._playhead):
                        self.count.reordered += 1
                    else:
                        self.gate.reject("late")
        if self.control is not None:
            while True:
                try:
                    data, addr = self.control.sock.recvfrom(256)
                except (BlockingIOError, InterruptedError):
                    break
                except ConnectionError:
                    continue
                word = data.decode("ascii", "replace").strip().lower()
                if word in CONTROL_COMMANDS:
                    self.request(word)
                    reply = f"ok {word}\n"
                else:
                    reply = f"error: unknown command {word[:20]!r}; expected park, engage or stop\n"
                self.count.control[word if word in CONTROL_COMMANDS else "unknown"] = (
                    self.count.control.get(word if word in CONTROL_COMMANDS else "unknown", 0)
                    + 1)
                try:
                    self.control.sock.sendto(reply.encode(), addr)
                except OSError:
                    pass

    def _wait_until(self, deadline: float, sel: selectors.BaseSelector) -> None:
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                self._ingest(time.monotonic())
                return
            if sel.select(left):
                self._ingest(time.monotonic())

    # ------------------------------------------------------------------ the loop
    def run(self) -> dict[str, Any]:
        """Run the session until stopped; the rig ends parked.

        SIGINT and SIGTERM are taken over (as ``stop``) while it runs, from the main thread;
        every BLAS is held to one thread; the recorder is closed at the end.

        Returns
        -------
        dict
            The session's summary (:meth:`summary`).
        """
        in_main = threading.current_thread() is threading.main_thread()
        old_handlers: dict[int, Any] = {}
        if in_main:
            for sig in (signal.SIGINT, signal.SIGTERM):
                old_handlers[sig] = signal.signal(sig, self._on_signal)
        switch = sys.getswitchinterval()
        sys.setswitchinterval(0.0005)  # the loop takes the interpreter back from a long step
        gc.collect()
        gc.freeze()  # what exists now is never scanned again: short collections in the loop
        sel = selectors.DefaultSelector()
        sel.register(self.receiver.sock, selectors.EVENT_READ)
        if self.control is not None:
            sel.register(self.control.sock, selectors.EVENT_READ)
        worker = StepWorker(self.algorithm)
        # one BLAS thread, as in simulate: a woken BLAS thread that is not scheduled stalls
        # the step past its deadline (the previous counts come back after)
        blas = single_threaded_blas()
        blas.__enter__()
        try:
            self._loop(sel, worker)
        finally:
            blas.__exit__(None, None, None)
            worker.close()
            sel.close()
            sys.setswitchinterval(switch)
            gc.unfreeze()
            for sig, h in old_handlers.items():
                signal.signal(sig, h)
            if self.recorder is not None:
                self.recorder.close()
            if self.opt.status_interval_s is not None:
                print(file=sys.stderr)
        return self.summary()

    def _loop(self, sel: selectors.BaseSelector, worker: StepWorker) -> None:
        dt, opt = self.dt, self.opt
        state: PlatformState = self.platform.neutral_state()
        self.model.reset(state)
        start = time.monotonic()
        self._start = start
        k = 0
        ph_base, ph_n = 0.0, 0  # playhead = ph_base + ph_n dt (no accumulated rounding)
        k_engage = 0
        plan: Plan | None = None
        accepted_at_park = self.gate.accepted
        park_started = math.nan
        last_valid_arrival = -math.inf
        status_next = start + (opt.status_interval_s or 0.0)
        status_from = (0, 0)
        seq = 0
        while True:
            tick = start + k * dt
            events: list[str] = []
            self._wait_until(tick, sel)
            now = time.monotonic()
            late = now - tick
            if late > 5 * dt:
                # a stall (the machine, a debugger): restart the schedule here, counted
                skipped = int(late / dt)
                start += skipped * dt
                tick = start + k * dt
                late = now - tick
                self.count.misses += skipped
            newest = self.buffer.newest
            if newest is not None:
                last_valid_arrival = max(last_valid_arrival, newest.arrival)
                if self.columns is None:
                    self._open_session(newest.extras)
            if self.preview.ready and self.preview.started and not self._preview_said:
                self._preview_said = True
                if self.preview.error is not None:
                    self.error = self.preview.error
                    self._stopping = self._hold_park = True
                    events.append(f"error:{type(self.error).__name__}")
                else:
                    self.requires = tuple(dict.fromkeys(self.requires + self.preview.needs))
                    if self.n_preview:
                        self.algorithm.set_preview_guessed(True, self.preview.effective)
                    events.append(f"preview:{self.preview.effective}")
                    if self.preview.message:
                        print(f"mpc-cueing run: {self.preview.message}", file=sys.stderr)
            for req in self._take_requests():
                events.append(f"command:{req}")
                if req == "stop":
                    self._stopping = True
                    self._hold_park = True
                elif req == "park":
                    self._hold_park = True
                elif req == "engage":
                    self._hold_park = False
            if opt.duration_s is not None and now - self._start >= opt.duration_s \
                    and not self._stopping:
                self._stopping = self._hold_park = True
                events.append("duration")
            active = self.state_name in (ENGAGING, RUNNING)
            reason = None
            if active:
                if self._hold_park:
                    reason = "command"
                elif now - last_valid_arrival > opt.timeout_s:
                    reason = "timeout"
                elif self.gate.consecutive >= opt.reject_limit:
                    reason = "rejected"
                elif self.error is not None:
                    reason = "error"
            if reason is not None:
                self.state_name = PARKING
                self.count.parks += 1
                park_started = now
                events.append(f"park:{reason}")
                plan = None
            if self.state_name == PARKED:
                if self._stopping:
                    break
                if self.gate.consecutive >= opt.reject_limit:
                    # a new time base (a restarted game): forget the old one
                    self.gate.resync()
                    self.buffer.clear()
                    accepted_at_park = self.gate.accepted
                fresh = (newest is not None and now - newest.arrival <= opt.timeout_s
                         and self.gate.accepted - accepted_at_park >= opt.engage_after)
                if fresh and not self._hold_park and self.error is None \
                        and self._preview_said:
                    assert newest is not None
                    ph_base, ph_n = newest.t - opt.buffer_s, -1
                    # the algorithm starts on the sample its first step gets, as in simulate
                    ref0, ex0 = self.buffer.at(ph_base)[:2]
                    first = faded_sample(0, k * dt, ref0, self._session_extras(ex0),
                                         fade_weight(0.0, opt.fade_s))
                    if worker.reset(first, state):
                        self.preview.reset()
                        self.state_name = ENGAGING
                        self.count.engages += 1
                        k_engage = k
                        events.append("engage")
            if self.state_name == PARKING and self._stopping and \
                    now - park_started > opt.max_park_s:
                events.append("park:abandoned")
                break

            fed, extras, tel, how, tel_t = REST, {}, np.full(6, math.nan), "none", math.nan
            solve_ms, latency = 0.0, math.nan
            src_arrival = math.nan
            if self.state_name in (ENGAGING, RUNNING):
                ph_n += 1
                playhead = ph_base + ph_n * dt
                assert newest is not None
                ahead = newest.t - playhead
                if ahead > opt.buffer_s + 5 * dt:
                    ph_base, ph_n = newest.t - opt.buffer_s, 0
                    playhead = ph_base
                    self.count.slips += 1
                    events.append("slip")
                ref, ex, how, src = self.buffer.at(playhead)
                self._playhead = playhead
                if how == "held":
                    self.count.held += 1
                tel, tel_t, src_arrival = ref, playhead, src.arrival
                w = fade_weight((k - k_engage) * dt, opt.fade_s)
                if w >= 1.0 and self.state_name == ENGAGING:
                    self.state_name = RUNNING
                    events.append("running")
                sample = faded_sample(k - k_engage, k * dt, ref, self._session_extras(ex), w)
                fed, extras = sample.reference, dict(sample.extras)
                window = self.preview.window_fn(k - k_engage, sample)
                cmd = None
                if worker.busy:
                    events.append("overrun:busy")
                else:
                    worker.submit(sample, window, state)
                    try:
                        res = worker.wait(tick + self.budget)
                    except Exception as exc:  # the algorithm failed: park, then stop
                        self.error = exc
                        self._stopping = self._hold_park = True
                        events.append(f"error:{type(exc).__name__}")
                        res = None
                    if res is not None:
                        cmd, solve_ms, plan = res
                    elif self.error is None:
                        events.append("overrun")
                if cmd is None:
                    self.count.overruns += 1
                    cmd, kind, plan = fallback_command(self.platform, plan, state, dt)
                    events.append(f"fallback:{kind}")
            elif self.state_name == PARKING:
                cmd = self.park.step(state)
            else:
                cmd = PlatformCommand.neutral()
            safe, clamps, state = platform_step(self.platform, self.model, cmd, state, dt)
            if self.state_name == PARKING and self.park.parked(state):
                self.state_name = PARKED
                self._playhead = math.inf
                self.count.park_times_s.append(time.monotonic() - park_started)
                events.append("parked")
                accepted_at_park = self.gate.accepted
                self.gate.resync()
                self.buffer.clear()
            lengths = (state.lengths if opt.actuator == "ideal"
                       else self.platform.inverse_kinematics(safe.pose))
            packet = encode_setpoint(self.send_format, seq, k * dt, safe.pose, lengths)
            if not self.sender.send(packet):
                self.count.send_errors += 1
                events.append("send-error")
            sent = time.monotonic()
            seq += 1
            if sent - tick > dt:
                self.count.misses += 1
                events.append("miss")
            if not math.isnan(src_arrival):
                latency = (sent - src_arrival) * 1e3
                self.count.latency_ms.append(latency)
            if clamps:
                events.append(f"clamp:{len(clamps)}")
            self.count.cycles += 1
            if self.recorder is not None:
                self.recorder.write(
                    t=k * dt, fed=np.asarray(fed), extras=extras, state=self.state_name,
                    tel_t=tel_t, tel_how=how, tel=np.asarray(tel), command=cmd.pose,
                    pose=safe.pose, velocity=_or(safe.velocity, state.velocity),
                    acceleration=_or(safe.acceleration, state.acceleration), lengths=lengths,
                    seq=seq - 1, wall=now - self._start,
                    late_ms=late * 1e3, solve_ms=solve_ms, cycle_ms=(sent - now) * 1e3,
                    latency_ms=latency, rejected=self.gate.rejected,
                    overruns=self.count.overruns, misses=self.count.misses, events=events)
            if opt.status_interval_s is not None and sent >= status_next:
                self._status(sent, status_from)
                status_from = (self.count.cycles, len(self.count.latency_ms))
                status_next = sent + opt.status_interval_s
            k += 1

    def _open_session(self, extras: dict[str, Any]) -> None:
        """The first valid sample fixes the session's columns: the preview is chosen from
        them, the record's header written."""
        have = set(extras) | set(self.requires)
        self.columns = tuple(k for k in OPTIONAL_COLUMNS if k in have)
        self.preview.start(self.columns)
        if self.recorder is not None:
            self.recorder.set_extras(self.columns)

    def _session_extras(self, extras: dict[str, Any]) -> dict[str, Any]:
        # what is fed is what is recorded: a replay through simulate sees the same samples
        cols = self.columns or ()
        return {k: extras[k] for k in cols if k in extras}

    # ------------------------------------------------------------------ reporting
    def _status(self, now: float, since: tuple[int, int]) -> None:
        c = self.count
        interval = self.opt.status_interval_s or 1.0
        rate = (c.cycles - since[0]) / interval
        lat = np.array(c.latency_ms[since[1]:])
        lat_txt = (f"latency {np.median(lat):5.2f}/{np.percentile(lat, 99):5.2f} ms"
                   if lat.size else "latency   -  ")
        line = (f"[{self.state_name:8s}] {now - self._start:7.1f} s  {rate:6.1f} Hz  "
                f"misses {c.misses}  overruns {c.overruns}  {lat_txt}  "
                f"rejected {self.gate.rejected}")
        end = "\r" if sys.stderr.isatty() else "\n"
        print(line, end=end, file=sys.stderr, flush=True)

    def summary(self) -> dict[str, Any]:
        """Counters of the session: cycles, deadline misses, overruns, rejections by reason,
        parks (and their times, s), latency (ms: median, p99, max), the preview mode used."""
        c = self.count
        lat = np.array(c.latency_ms)
        return {
            "cycles": c.cycles, "misses": c.misses, "overruns": c.overruns,
            "rejected": dict(self.gate.counts), "accepted": self.gate.accepted,
            "engages": c.engages, "parks": c.parks, "park_times_s": list(c.park_times_s),
            "held": c.held, "slips": c.slips, "reordered": c.reordered,
            "send_errors": c.send_errors, "preview": self.preview.effective,
            "control": dict(c.control), "state": self.state_name,
            "latency_ms": ({"median": float(np.median(lat)),
                            "p99": float(np.percentile(lat, 99)), "max": float(lat.max())}
                           if lat.size else None),
            "error": None if self.error is None else f"{type(self.error).__name__}: "
                                                     f"{self.error}",
        }


def _or(a: np.ndarray | None, b: np.ndarray) -> np.ndarray:
    return b if a is None else a
