"""Vestibular perception models (otoliths, semicircular canals) and the model registry.

Registered names (:func:`get_perception`):

* ``identity`` -- perfect perception (:class:`IdentityPerception`);
* ``reid-nahon`` -- Reid & Nahon (1985), as tabulated in Capustiac et al., *A Human
  Centered Control Strategy for a Driving Simulator*, Table II;
* ``telban-cardullo`` -- Telban & Cardullo (2005), full canal with lead;
* ``telban-cardullo-simplified`` -- Telban & Cardullo otolith with the canal as read in
  *Evaluating the Fidelity of a Scale Model Hexapod Motion Simulator*, eq. 3,
  ``5.73 * 80 s^2 / ((1 + 80 s)(1 + 5.73 s))``.

See :mod:`mpc_cueing.perception.vestibular` for the transfer functions and
:mod:`mpc_cueing.perception.base` for the deviation-from-rest convention.
"""

from typing import Any

from .base import (
    REST,
    ROTATION_THRESHOLDS_DEG_S,
    SPECIFIC_FORCE_THRESHOLDS,
    IdentityPerception,
    PerceptionModel,
    default_thresholds,
    deviation_from_rest,
)
from .blocks import ChannelDynamics, FirstOrderBlock
from .statespace import StateSpaceModel
from .vestibular import (
    DEFAULT_HOLD,
    MODEL_BUILDERS,
    CasadiModel,
    VestibularModel,
    canal_reid_nahon,
    canal_telban_cardullo,
    canal_telban_cardullo_simplified,
    deadzone,
    otolith_reid_nahon,
    otolith_telban_cardullo,
    reid_nahon,
    telban_cardullo,
    telban_cardullo_simplified,
)

__all__ = ["PerceptionModel", "IdentityPerception", "REST", "deviation_from_rest",
           "default_thresholds", "SPECIFIC_FORCE_THRESHOLDS", "ROTATION_THRESHOLDS_DEG_S",
           "get_perception", "perception_names", "VestibularModel", "StateSpaceModel",
           "CasadiModel", "ChannelDynamics", "FirstOrderBlock", "deadzone",
           "otolith_reid_nahon", "canal_reid_nahon", "otolith_telban_cardullo",
           "canal_telban_cardullo", "canal_telban_cardullo_simplified", "reid_nahon",
           "telban_cardullo", "telban_cardullo_simplified", "DEFAULT_HOLD"]

_MODELS: dict[str, Any] = {"identity": IdentityPerception, **MODEL_BUILDERS}


def perception_names() -> list[str]:
    """Names accepted by :func:`get_perception`."""
    return sorted(_MODELS)


def get_perception(name: str, **params: Any) -> PerceptionModel:
    """The perception model registered under ``name``.

    Parameters
    ----------
    name : str
        One of :func:`perception_names`.
    **params
        Passed to the builder: ``thresholds`` (all models), ``hold`` (the discrete models'
        hold order, see :class:`~mpc_cueing.perception.vestibular.VestibularModel`),
        ``otolith`` and ``canal`` parameter overrides (the vestibular models, see e.g.
        :func:`~mpc_cueing.perception.vestibular.reid_nahon`).

    Raises
    ------
    ValueError
        For an unknown name (the message lists the known ones) or bad parameters.
    """
    try:
        builder = _MODELS[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown perception model {name!r}; expected one of "
                         f"{', '.join(perception_names())}") from None
    try:
        return builder(**params)
    except TypeError as exc:
        raise ValueError(f"perception model {name!r}: {exc}") from None
