"""The receding-horizon MPC cueing controller (``mpc``).

At every control step the controller solves the condensed QP of
:class:`~mpc_cueing.cueing.mpc.qp.CondensedQP`: minimise the simulator's perceived error
against the vehicle's (both through the same vestibular model) over the horizon, plus washout,
effort and terminal terms, inside the platform's DOF and actuator limits; it applies the first
move (one control step of the first block's acceleration) and starts again.

Feedback: the platform part of the initial condition is the achieved
:class:`~mpc_cueing.platforms.base.PlatformState`; the simulator's perception state is advanced
every step from the exact (nonlinear) motion the achieved state produces at the head, and the
vehicle's from the actual reference sample, both exactly as the harness evaluates them.

Preview: the harness fills the preview window (``oracle``, ``hold``, ``decay``, ``vehicle``,
``lap``), used as given or replaced by a prediction (:mod:`~mpc_cueing.cueing.mpc.reference`);
the vehicle's perceived reference over the horizon is the vestibular model run on it from the
current vehicle perception state. A window that is a guess (held, or marked so by
:meth:`MPCCueing.set_preview_guessed`) is solved with the hold weights, which discount what a
guess cannot know; the true future with the base ones.

Safety and fallbacks, each counted in :meth:`MPCCueing.diagnostics`: a solution's first move
that the platform's safety projection would change materially, or from which the safety
layer's braking could not stop the platform, is replaced by the layer's own move (the plan is
kept; ``projected_moves``). When the solver does not return a solved status (iteration cap,
time limit, infeasibility, numerical failure, an injected failure), the controller applies the
previous plan shifted by one step (open loop, checked the same way); when that plan is
exhausted or fails the check, the safe washout (:mod:`~mpc_cueing.cueing.mpc.safety`). The
harness's safety layer still projects whatever is applied. The offline whole-trajectory
design is :mod:`~mpc_cueing.cueing.mpc.offline`.

The file is over 500 lines because the step and the state it carries from one step to the
next are one unit, with the read-only views the tools read of that state beside them (their
docstrings are the tools' reference). Each other concern the step uses is an object in its
own module: the settings (:mod:`.settings`), the problem (:mod:`.problem`), the reference
over the horizon and the blend prediction's filters (:mod:`.reference`, :mod:`.blend`), the
two solvers (:mod:`.solvers`), the actuator rows' linearisation (:mod:`.actuator_rows`), the
answer check (:mod:`.answer_check`), the counters (:mod:`.solve_log`), the safety checks
(:mod:`.safety`); the offline design is :mod:`.offline`.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from ..._threads import pin_blas_threads
from ...perception.base import REST, PerceptionModel
from ...platforms.base import Platform, PlatformCommand, PlatformState
from ...qp import QPResult, QPSolver
from ...signals import Sample
from ..base import ConfigError, CueingAlgorithm, find_tuned, merge_parameters
from .actuator_rows import ActuatorRows
from .answer_check import AnswerCheck
from .model import sensed_deviation
from .problem import MPCProblem
from .reference import ReferencePrediction
from .relinearise import StateLinearisation
from .safety import MotionSafety
from .settings import MPCSettings
from .solve_log import SolveLog
from .solvers import SolverPair

__all__ = ["MPCCueing"]


class MPCCueing(CueingAlgorithm):
    """Model predictive motion cueing on a perception model.

    Every step solves the condensed QP of the problem (:class:`~.problem.MPCProblem`) from the
    achieved platform state and applies its first move, checked by the safety object
    (:class:`~.safety.MotionSafety`), which also supplies the fallbacks. The settings are
    :class:`~.settings.MPCSettings`, whose fields document every parameter, its unit and its
    default; they are given as a nested ``parameters`` table (:meth:`default_parameters`,
    config files, the tuner's dotted names) or as ``settings``. On a platform with a shipped
    table ``mpc_cueing/tuned/<preset>-mpc.json`` (found by the platform's fingerprint,
    :func:`~mpc_cueing.cueing.base.find_tuned`) the defaults are that table's values where it
    has one, and the caller's parameters go over them (``tuned_table``: its file, or None).

    Attributes
    ----------
    settings : MPCSettings
        The validated settings.
    preview_samples : int
        The horizon in samples.
    model : PredictionModel
        The prediction model.
    lifted : LiftedModel
        The model lifted over the horizon's blocks.
    qp : CondensedQP
        The base QP (``qp_hold``: the held-preview QP, or None).
    safety : MotionSafety
        The admissibility checks and the safe washout.
    fail_next : int
        Test hook: the next ``fail_next`` solves are reported as failed (the fallback path).
    last_result : QPResult or None
        The last solve's outcome.
    """

    name = "mpc"
    description = "model predictive cueing on the perception model (CasADi model, OSQP)"

    def __init__(self, platform: Platform, dt: float = 0.01,
                 perception: PerceptionModel | None = None,
                 parameters: Mapping[str, Any] | None = None, *,
                 settings: MPCSettings | None = None) -> None:
        """
        Parameters
        ----------
        platform : Platform
            The platform the MPC moves (its limits, kinematics and DOFs).
        dt : float
            Control step, s.
        perception : PerceptionModel, optional
            The vestibular model of the perceived error; default: identity.
        parameters : mapping, optional
            Overrides of :meth:`default_parameters` (nested tables, SI units; see
            :class:`~.settings.MPCSettings` for every field). On a platform with a shipped
            table they go over that table's values.
        settings : MPCSettings, optional
            The complete settings instead of ``parameters`` (no shipped table is applied).
        """
        if settings is not None:
            if parameters is not None:
                raise ConfigError("mpc: give parameters or settings, not both")
            if not isinstance(settings, MPCSettings):
                raise ConfigError(f"mpc: settings must be an MPCSettings, got "
                                  f"{type(settings).__name__}")
            self.tuned_table = None
            super().__init__(platform, dt, perception, settings.to_dict())
            return
        # a platform with a shipped MPC table (mpc_cueing/tuned/<preset>-mpc.json, found by
        # the platform's fingerprint) starts from it; the caller's parameters go over it
        found = find_tuned("mpc", platform)
        if found.reason:
            warnings.warn(found.reason, UserWarning, stacklevel=2)
        tuned = found.parameters
        if tuned:
            parameters = merge_parameters(merge_parameters(self.default_parameters(), tuned),
                                          parameters)
        self.tuned_table = found.path if tuned else None
        super().__init__(platform, dt, perception, parameters)

    @classmethod
    def default_parameters(cls) -> dict[str, Any]:
        """The full parameter table with its defaults (:class:`~.settings.MPCSettings`).

        Returns
        -------
        dict
            Nested tables (``weights``, ``constraints``, ``solver``, ...), SI units.
        """
        return MPCSettings().to_dict()

    # ------------------------------------------------------------------ configuration
    def _configure(self, p: dict[str, Any]) -> None:
        dt = self.dt
        #: the validated settings (the parameter table is :attr:`parameters`)
        self.settings = st = MPCSettings.from_dict(p)
        #: the prediction model and the QPs (:class:`~.problem.MPCProblem`)
        self.problem = pb = MPCProblem.build(self.platform, self.perception, dt, st)
        self.H = self.preview_samples = pb.horizon_steps
        self.blocks, self.model, self.lifted = pb.blocks, pb.model, pb.lifted
        self.qp, self.qp_hold = pb.qp, pb.qp_hold
        self._accept_inaccurate = bool(st.solver.accept_inaccurate)
        self._A = np.array(pb.constraint_matrix)
        #: the base QP's solver and the hold QP's, with their time budget
        self._solvers = SolverPair(pb, self._A)
        self._state_lin = StateLinearisation.from_parameters(
            st.linearisation.to_dict(), self.model, self.lifted, self.platform)
        for name, qc_ in (("preview", self.qp), ("hold", self.qp_hold)):
            if self._state_lin is not None and qc_ is not None:
                self._state_lin.attach(name, qc_)
        self._plan_buf = np.empty((self.lifted.block_of_sample.size, self.model.nd))
        #: every answer passes it before anything keeps it (it reads A as relinearised)
        self._answer_check = AnswerCheck(self._A, self.qp.A_mask)
        #: the admissibility checks and the safe washout
        self.safety = MotionSafety(self.platform, dt, self.model.dofs,
                                   float(st.fallback.washout_frequency))
        self._amax = self.safety.amax
        self._neg_amax = -self._amax
        #: the reference over the horizon (the preview or a prediction) and its filters
        self._reference = ReferencePrediction(pb, st.hold.detect)
        self._all_dofs = bool(np.array_equal(self.model.dofs, np.arange(6)))
        self._relin_every = int(st.constraints.relinearise_every)
        #: the actuator rows about the predicted plan (their slopes: in place in A)
        self._actuators = ActuatorRows(self.qp, self.platform, self._A, self._relin_every)
        self._yaw_step = pb.yaw_step
        # whether a guessed preview (set_preview_guessed) is solved with the hold weights
        self._guesses_held = bool(st.hold.guesses) and self.qp_hold is not None
        self._guess_on_hold = False  # (what set_preview_guessed decides for the coming runs)
        # the generic kinematics: the model's compiled CasADi expression of the same
        self._generic_head = type(self.platform).head_motion is Platform.head_motion
        self.fail_next = 0  # test hook: the next ``fail_next`` solves are reported failed
        self._reset_internal(None, self.platform.neutral_state())

    # ------------------------------------------------------------------ state
    def _reset_internal(self, initial: Sample | None, state: PlatformState) -> None:
        m = self.model
        u0 = np.zeros(6) if initial is None else initial.reference - REST
        self._z_veh = m.steady_state(u0)
        self._z_sim = m.steady_state(self._sensed(state))
        self._yaw_lin = 0.0  # the yaw the cost is linearised about (both QPs follow it)
        if self._state_lin is not None:
            self._state_lin.reset()
        self._since_yaw = 0
        # the QPs whose solver has not yet been given the P of the current linearisation
        self._P_pending: set[str] = {name for name, qc in (("preview", self.qp),
                                                          ("hold", self.qp_hold))
                                     if qc is not None and qc.yaw != 0.0}
        self._k = 0
        self._x: np.ndarray | None = None  # last accepted solution
        self._actuators.reset()
        self._answer_check.stale()  # (its copy of A: refreshed when A moved)
        self._active = "preview"
        self._plan: np.ndarray | None = None  # (H, nd) fine accelerations of the last plan
        self._plan_pos = 0
        self._log = SolveLog()  # the counters and per-solve records of diagnostics()
        self.last_exception: str | None = None
        self.last_result: QPResult | None = None

    def set_preview_guessed(self, guessed: bool, mode: str | None = None) -> None:
        """Whether the coming runs' preview windows are a real-time guess: with
        ``hold.guesses`` (the default) such a window is solved with the hold QP's weights,
        as a held preview is; a window not so marked is taken for the true future (the base
        weights). A ``decay`` window (the current sample, fading) is solved with the hold
        weights whatever ``hold.guesses`` says: it is a held sample's kind of guess, not a
        model's prediction.

        Parameters
        ----------
        guessed : bool
            Whether the windows are a prediction.
        mode : str, optional
            The preview mode they come from (``decay``, ``vehicle``, ``lap``, ...), when known.
        """
        # (a decaying sample is weighed as a held one whatever hold.guesses says)
        self._guess_on_hold = bool(guessed) and (self._guesses_held or mode == "decay")

    def reset(self, initial: Sample, state: PlatformState) -> None:
        """Start a run; pins the process's BLAS to one thread
        (:func:`mpc_cueing._threads.pin_blas_threads`): the step's products are small, and a
        woken BLAS thread that is not scheduled stalls the step past its deadline.

        Parameters
        ----------
        initial : Sample
            The first reference sample (the vehicle's perception starts in its steady state).
        state : PlatformState
            The platform's achieved state at the start.
        """
        pin_blas_threads()
        self._reset_internal(initial, state)

    # ------------------------------------------------------------------ step
    def step(self, sample: Sample, preview: np.ndarray | None,
             state: PlatformState) -> PlatformCommand:
        m, qp = self.model, self.qp
        dofs = m.dofs
        # perception states: the simulator's from the achieved motion, the vehicle's from the
        # reference (harness convention: start in the steady state of the first sample)
        if self._k > 0:
            u_sim = self._sensed(state)
            if self._k == 1:
                self._z_sim = m.steady_state(u_sim)
            else:
                self._z_sim = m.Az @ self._z_sim + m.Bz @ u_sim
        ref_dev = sample.reference - REST
        if self._k == 0:
            self._z_veh = m.steady_state(ref_dev)
        reference = self._reference
        reference.observe(ref_dev, self._k == 0)
        kind, preview, held = reference.classify(sample, preview)
        self._log.counts["hold_predictions"] += held and kind == "blend"
        # a preview that is the current sample held (no prediction), or another guess, is
        # solved with the hold weights; a known future with the base ones
        hold = (held or self._guess_on_hold) and self.qp_hold is not None
        active = "hold" if hold else "preview"
        solver = self._solvers.hold if hold else self._solvers.preview
        qc = self.qp_hold if hold else qp
        assert solver is not None and qc is not None
        if self._all_dofs:
            s0 = np.concatenate([state.pose, state.velocity])
            a_prev = state.acceleration
        else:
            s0 = np.concatenate([state.pose[dofs], state.velocity[dofs]])
            a_prev = state.acceleration[dofs]
        self._since_yaw += 1
        if (self._yaw_step and abs(state.pose[5] - self._yaw_lin) >= self._yaw_step
                and self._since_yaw >= self._relin_every):
            self._yaw_lin = float(state.pose[5])
            self._since_yaw = 0
            self._P_pending = {"preview", "hold"}
            self._log.counts["yaw_relinearisations"] += 1
        Pnew = None
        if active in self._P_pending:
            qc.set_yaw(self._yaw_lin)
            Pnew = qc.P
            self._P_pending.discard(active)
        # (after set_yaw: Q_r moves with the linearisation; only the false-cue rows and the
        # state linearisation read r whole)
        r, qr = reference.terms(kind, qc, preview, ref_dev,
                                qp.fc is not None or self._state_lin is not None)
        if self._state_lin is not None:
            # the state linearisation moves Q_r and shifts r: the cost takes Q_r r whole
            P_state, r = self._state_lin.update(
                active, s0, r, None if self._plan is None else self._plan[self._plan_pos:])
            Pnew = P_state if P_state is not None else Pnew
            qr = None
        q = qc.linear_cost(s0, self._z_sim - self._z_veh, r, a_prev, qr=qr)
        l, u = qp.bounds(s0)
        if qp.fc is not None:
            assert r is not None
            qp.false_cue_bounds(s0, self._z_sim, self._z_veh, r, l, u)
        if qp.na and self._actuators.update(s0, self._x, l, u):
            self._answer_check.stale()
        A = self._actuators.new_matrix(active)
        if active != self._active and self._x is not None:
            solver.warm_start(self._x)
        self._active = active
        for b in (l, u):  # (the ufuncs: np.clip's wrapper costs more than the clipping)
            np.maximum(b, -1e30, out=b)
            np.minimum(b, 1e30, out=b)
        t0, c0 = time.perf_counter(), time.thread_time()
        try:
            solver.update(q=q, l=l, u=u, A=A, P=Pnew)
            res = solver.solve()
        except Exception as exc:  # noqa: BLE001 - a backend's failure must not end the run
            self._log.counts["solver_exceptions"] += 1
            self.last_exception = f"{type(exc).__name__}: {exc}"
            res = QPResult(None, "failed", 0, 0.0)
        if hold:
            self._log.counts["hold_solves"] += 1
        core = self._solvers.cores.get(active)
        if core is not None:
            self._log.counts["certified"] += core.finished
            self._log.counts["second_stages"] += core.stages >= 2
        if self.fail_next > 0:
            self.fail_next -= 1
            res = QPResult(None, "failed", res.iterations, res.solve_time)
        if res.ok and not self._answer_check(res.x, l, u):
            self._log.counts["rejected_answers"] += 1
            res = QPResult(None, "failed", res.iterations, res.solve_time)
        elapsed = time.perf_counter() - t0
        self._log.record(res, elapsed * 1e3, (time.thread_time() - c0) * 1e3)
        self.last_result = res
        cmd = None
        # a solve stopped at the iteration cap short of the tolerance may be far off in its
        # first move (OSQP's "solved inaccurate"): solver.accept_inaccurate decides
        usable = res.ok and (res.status in ("solved", "rescued") or self._accept_inaccurate)
        if self._k == 0:
            # the harness starts the simulator's perception in the steady state of the first
            # sample: the first step stays at the achieved state's rest (a = 0), so that this
            # start is the one the model assumed, and the QP above only warms the solver up
            cmd = self._command(state, np.zeros(m.nd))
        elif usable:
            assert res.x is not None
            # the input box is hard: clip the solver's tolerance-sized excursions beyond it
            # (np.clip's two ufuncs in its order, without its wrapper)
            acc = np.minimum(np.maximum(qp.accelerations(res.x), self._neg_amax), self._amax)
            cmd = self._command(state, acc[0])
            # near the strokes the first move may ask more than the safety layer allows (the
            # QP holds the strokes through a linearisation and does not model the braking
            # that must stay possible): the move applied is the layer's, the plan is kept
            safe = self.safety.made_safe(cmd, state)
            if safe is not cmd:
                self._log.counts["projected_moves"] += 1
            cmd = safe
            self._x = res.x
            # (the fine-grid plan in its kept buffer: nothing holds the last one past a step)
            self._plan = np.take(acc, self.lifted.block_of_sample, axis=0, out=self._plan_buf)
            self._plan_pos = 1
        if not usable:
            # whatever the solver holds (an iterate, a working set) must not seed the next
            self._log.counts["solver_failures"] += 1
            self._reset_solver(solver)
        if cmd is None:
            cmd = self._fallback(state)
        elif self._k == 0 and res.ok:
            assert res.x is not None
            self._x = res.x
        # advance the vehicle's perception state by the actual sample
        self._z_veh = m.Az @ self._z_veh + m.Bz @ ref_dev
        self._k += 1
        self._log.counts["steps"] += 1
        return cmd

    #: Tolerance of the answer check, in row units (:attr:`.answer_check.AnswerCheck.TOL`).
    ANSWER_TOL = AnswerCheck.TOL

    def _reset_solver(self, solver: QPSolver) -> None:
        """Reset ``solver`` after a failure (an exception in the reset is counted, the solver
        is rebuilt on the next failure's reset at the latest)."""
        try:
            solver.reset()
        except Exception as exc:  # noqa: BLE001 - counted; the fallback is already applied
            self._log.counts["solver_exceptions"] += 1
            self.last_exception = f"{type(exc).__name__}: {exc}"

    def _sensed(self, state: PlatformState) -> np.ndarray:
        """The exact deviation from rest ``(f - (0, 0, g), omega)`` (6,) at the head for the
        achieved state, by the platform's own head motion (as the harness evaluates it)."""
        if self._generic_head:
            # the model's expression in plain floats: a CasADi call costs more than its math
            return sensed_deviation(state.pose, state.velocity, state.acceleration,
                                    self.platform.head_position)
        f, omega = self.platform.head_motion(state.pose, state.velocity, state.acceleration)
        return np.concatenate([np.asarray(f, float) - REST[:3], np.asarray(omega, float)])

    def _command(self, state: PlatformState, a: np.ndarray) -> PlatformCommand:
        """The command one step of DOF acceleration ``a`` reaches from ``state``."""
        m = self.model
        dofs = m.dofs
        if self._all_dofs:
            s1 = m.As @ np.concatenate([state.pose, state.velocity]) + m.Bs @ a
            return PlatformCommand(s1[:6], s1[6:], np.array(a, dtype=float))
        s0 = np.concatenate([state.pose[dofs], state.velocity[dofs]])
        s1 = m.As @ s0 + m.Bs @ a
        pose, vel, acc = np.zeros(6), np.zeros(6), np.zeros(6)
        pose[dofs], vel[dofs], acc[dofs] = s1[:m.nd], s1[m.nd:], a
        return PlatformCommand(pose, vel, acc)

    def _fallback(self, state: PlatformState) -> PlatformCommand:
        """The previous plan's next move while it is admissible, else the safe washout
        (:meth:`~.safety.MotionSafety.fallback`); counts which."""
        plan = self._plan if self._plan_pos < self.H else None
        cmd, shifted = self.safety.fallback(state, plan, self._plan_pos, self._command)
        if shifted:
            self._plan_pos += 1
            self._log.counts["fallback_shifted_plan"] += 1
            return cmd
        self._plan = None
        self._x = None
        self._log.counts["fallback_washout"] += 1
        return cmd

    # ------------------------------------------------------------------ diagnostics
    def diagnostics(self) -> dict[str, Any]:
        d = self._log.counters()
        d["backend"] = self._solvers.backend
        d["fallbacks"] = d["fallback_shifted_plan"] + d["fallback_washout"]
        d["rescues"], d["rescue_failures"] = self._solvers.rescue_counts()
        d["n_variables"] = int(self.qp.n)
        d["n_constraints"] = int(self.qp.m)
        d.update(self._log.timings())
        return d

    # ------------------------------------------------------------------ for tools
    # What the C export, the verification replay and the benchmarks read of a built
    # controller: read-only views, so that no tool reaches into the step's private state.
    def solver(self, mode: str = "preview") -> QPSolver:
        """The QP solver the step calls for ``mode``.

        Parameters
        ----------
        mode : {"preview", "hold"}
            ``preview``: the base QP's; ``hold``: the hold QP's (the base QP's when the
            controller has no hold QP).

        Returns
        -------
        QPSolver
            As the step calls it: whitened (:class:`~.whiten.WhitenedSolver`) and with its
            rescue when those are on.
        """
        return self._solvers.get(mode)

    def wrap_solver(self, mode: str, wrap: Callable[[QPSolver], QPSolver]) -> QPSolver:
        """Put ``wrap(solver)`` in the place of the solver the step calls for ``mode``: for
        measurement tools that watch the QPs the step solves (the speed suite's recorder). The
        wrapper must answer the step's calls as the solver does.

        Parameters
        ----------
        mode : {"preview", "hold"}
            As for :meth:`solver` (``hold`` without a hold QP: the base QP's solver).
        wrap : callable
            ``wrap(solver) -> QPSolver``.

        Returns
        -------
        QPSolver
            The wrapper, now the one the step calls.
        """
        return self._solvers.wrap(mode, wrap)

    def two_stage_core(self, mode: str = "preview") -> Any:
        """The two-stage (OSQP, then DAQP's finish) solver of a mode.

        Parameters
        ----------
        mode : {"preview", "hold"}
            As for :meth:`solver`.

        Returns
        -------
        OSQPSolver or None
            None when that QP is not solved in two stages.
        """
        return self._solvers.core(mode)

    @property
    def backend(self) -> str:
        """The QP backend (``solver.backend``: ``daqp``, ``osqp`` or ``piqp``)."""
        return str(self._solvers.backend)

    @property
    def constraint_matrix(self) -> np.ndarray:
        """``A`` of the QP in the original variables, with the actuator rows as last
        relinearised (rows scaled to their limits; read-only view)."""
        v = self._A.view()
        v.flags.writeable = False
        return v

    @property
    def last_solution(self) -> np.ndarray | None:
        """The last solution the controller accepted (the QP's variables), or None after a
        reset or a washout fallback: what it linearises the actuator rows about."""
        return self._x

    @property
    def acceleration_limits(self) -> np.ndarray:
        """The acceleration limits of the MPC's DOFs (m/s^2, rad/s^2), the box of its input."""
        return np.array(self._amax, dtype=float)

    @property
    def time_budget(self) -> float:
        """The time budget of a solve, s (``solver.max_time_ms``; 0: none)."""
        return float(self._solvers.max_time)

    @property
    def yaw_step(self) -> float:
        """The yaw change that relinearises the cost, rad (0: never; the QP does not
        depend on yaw, or ``linearisation.yaw_step`` is 0)."""
        return float(self._yaw_step)

    @property
    def state_relinearised(self) -> bool:
        """Whether the cost is relinearised along the predicted motion (a platform whose
        translations follow its yaw, ``linearisation.state_every`` or ``state_threshold``
        not 0; :mod:`~mpc_cueing.cueing.mpc.relinearise`)."""
        return self._state_lin is not None

    @property
    def predictor_kind(self) -> str:
        """``predictor.kind``: how the reference over the horizon is predicted."""
        return str(self._reference.kind)

    def hold_prediction(self) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """The blend prediction that replaces a held preview, or None when there is none.

        Returns
        -------
        (lp_gain, decay, band_gain) or None
            ``lp_gain`` (6,): the one-step gains of the low-pass of the reference deviation;
            ``decay`` (H, 6): the weight of the band-limited rest at each horizon sample;
            ``band_gain`` (6,): the one-step gains of the band limit of the rest ``dev - lp``
            (1: none, ``band = dev - lp``). The prediction is ``lp + decay * band`` plus
            ``dev - lp - band`` on horizon sample 0.
        """
        return self._reference.hold_prediction()

    def remaining_plan(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The fine-grid DOF accelerations of the last plan still ahead, and their DOFs (see
        :meth:`CueingAlgorithm.remaining_plan`); None once a fallback has dropped the plan.

        Returns
        -------
        (accelerations, dofs) or None
            ``accelerations`` (N, nd), the next step's first, N is 0 once used up; ``dofs``
            (nd,).
        """
        if self._plan is None:
            return None
        return (np.array(self._plan[self._plan_pos:], dtype=float),
                np.array(self.model.dofs))

