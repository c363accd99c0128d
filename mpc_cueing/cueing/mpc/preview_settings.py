"""The settings of what the MPC does with the preview window: :class:`PredictorSettings`
(``predictor``: use it as given, or predict the reference from the current sample) and
:class:`HoldSettings` (``hold``: a preview that is the current sample held, its weights and
prediction).

They are groups of :class:`~mpc_cueing.cueing.mpc.settings.MPCSettings` (re-exported from
:mod:`~mpc_cueing.cueing.mpc.settings`), checked as the others are
(:class:`~.settings_checks.SettingsGroup`); the controller's side is
:mod:`~mpc_cueing.cueing.mpc.reference`. Times are s, one number or six (one per perceived
channel f_x, f_y, f_z, omega_x, omega_y, omega_z).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ..base import ConfigError
from .settings_checks import SIX_ONES, SettingsGroup, per_channel, six_weights

__all__ = ["PredictorSettings", "HoldSettings"]


@dataclass(frozen=True)
class PredictorSettings(SettingsGroup):
    """How the reference over the horizon is predicted (``predictor``).

    Attributes
    ----------
    kind : {"preview", "decay", "blend"}
        ``"preview"`` (the default) uses the harness's preview window as given (oracle, hold
        or decay; a held preview is then handled by :class:`HoldSettings`); ``"decay"``
        ignores rows after the first and lets the current deviation from rest decay as
        ``exp(-t / decay_time)``, a predictor that needs only the current sample;
        ``"blend"`` holds the low-passed reference (first order, ``lowpass_time``) and lets
        the rest decay: sustained cues are held, transients decay. As a ``kind`` the
        prediction replaces every preview, a true future too.
    decay_time, lowpass_time : float or sequence of 6 floats
        s, positive, a number or one per perceived channel.
    band_time : float or sequence of 6 floats
        s, >= 0 (0 = none): the time constant of the first-order low-pass that band-limits
        the decaying part of the blend prediction (see :class:`HoldSettings`); the default
        is that of ``hold.band_time``.
    """

    kind: str = "preview"
    decay_time: Any = 1.0
    lowpass_time: Any = 1.0
    band_time: Any = (0.3, 0.05, 0.015, 0.03, 0.07, 0.03)

    def _validate(self) -> None:
        if self.kind not in ("preview", "decay", "blend"):
            raise ConfigError(f"mpc: predictor.kind must be 'preview', 'decay' or 'blend', "
                              f"got {self.kind!r}")
        for key in ("decay_time", "lowpass_time"):
            per_channel(getattr(self, key), f"predictor.{key}", positive=True)
        per_channel(self.band_time, "predictor.band_time")


@dataclass(frozen=True)
class HoldSettings(SettingsGroup):
    """What is done when the preview carries no prediction (``hold``): every row equal to the
    first (the harness's ``hold`` mode, or no preview) with ``predictor.kind = "preview"``; and
    whether another real-time guess is weighed the same way (``guesses``).

    When ``perceived`` or ``perceived_decay_time`` differ from the base weights, a second QP
    with the same constraint rows and these weights is built and solved instead of the base
    one on such steps (warm started from the last solution when it takes over).

    Attributes
    ----------
    detect : bool
        Whether a held preview is recognised (the default); false: it is used as it is, with
        the base weights.
    perceived : sequence of 6 floats
        Perceived-error weights on such steps.
    perceived_decay_time : float or sequence of 6 floats
        s (0 = none); the weight of horizon sample ``i`` decays as ``exp(-t_i / T_c)``: the
        far horizon of a guess counts less. The defaults discount f_z fast (a bump is over in
        a tenth of a second) and the roll and pitch rates over about a second.
    predictor : {"blend", "held"}
        ``"blend"`` (the default) replaces the held rows by the blend prediction (see
        :class:`PredictorSettings`) with this table's ``lowpass_time`` and ``decay_time``; a
        true future is never replaced. ``"held"`` keeps the held rows.
    lowpass_time, decay_time : float or sequence of 6 floats
        s, positive, of the blend prediction. The defaults hold a sustained longitudinal
        force (braking, accelerating) and let the rest decay.
    guesses : bool
        Whether a model's prediction that the harness or the runtime marks as a real-time
        guess (:meth:`~mpc_cueing.cueing.base.CueingAlgorithm.set_preview_guessed`: the
        ``vehicle`` and ``lap`` modes) is solved with these weights too (the default), or with
        the base ones like a known future. A ``decay`` preview, the current sample fading, is
        always solved with these weights, as a held one is. A model's prediction of the car
        is a guess as much as a held sample: it knows the car's response to what the driver
        does now, not the road's next bump nor the rotation rates the driver's next inputs
        will bring, which these weights discount.
    band_time : float or sequence of 6 floats
        s, >= 0 (0 = none): the blend prediction's decaying part is the *band-limited* rest,
        a first-order low-pass of this time constant of the current deviation minus the held
        low-pass. What is faster than ``band_time`` (road noise, a bump) is in the current
        sample (horizon sample 0) only and never predicted to persist: a transient that could
        last is slow; extrapolating a noise sample over ``decay_time`` makes the tilt chase
        it. The defaults are a tenth of the default ``decay_time``: a
        transient predicted to last ``T_d`` is band-limited to ten times its decay rate (the
        sustained f_x of braking passes, road noise does not).
    """

    detect: bool = True
    perceived: Any = SIX_ONES
    perceived_decay_time: Any = (0.0, 0.0, 0.15, 1.0, 0.7, 0.0)
    predictor: str = "blend"
    lowpass_time: Any = (0.5, 10.0, 10.0, 10.0, 10.0, 10.0)
    decay_time: Any = (3.0, 0.5, 0.15, 0.3, 0.7, 0.3)
    band_time: Any = (0.3, 0.05, 0.015, 0.03, 0.07, 0.03)
    guesses: bool = True

    def _validate(self) -> None:
        if not isinstance(self.detect, bool):
            raise ConfigError("mpc: hold.detect must be true or false")
        if not isinstance(self.guesses, bool):
            raise ConfigError("mpc: hold.guesses must be true or false")
        six_weights(self.perceived, "hold.perceived")
        per_channel(self.perceived_decay_time, "hold.perceived_decay_time")
        if self.predictor not in ("held", "blend"):
            raise ConfigError(f"mpc: hold.predictor must be 'held' or 'blend', got "
                              f"{self.predictor!r}")
        for key in ("decay_time", "lowpass_time"):
            per_channel(getattr(self, key), f"hold.{key}", positive=True)
        per_channel(self.band_time, "hold.band_time")
