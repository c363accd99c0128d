"""One quantitative claim of a seed paper, checked by running the toolkit the paper's way.

Each paper module of :mod:`mpc_cueing.reproduce` (``paper000`` ... ``paper003``) exposes
``claims(quick: bool = False, figures: Path | None = None) -> list[Claim]``: it runs that
paper's own setup (platform, controller, perception model and parameters, thresholds,
manoeuvre and its way of counting) and returns one :class:`Claim` per number the paper
states. ``quick`` shortens the runs (tests) without changing what is compared; ``figures``
is a directory where the module writes the PNGs of the paper's figures it reproduces.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any, Literal

Comparison = Literal["abs", "rel", "max", "min", "true"]


@dataclass(frozen=True)
class Claim:
    """A paper's claim, the toolkit's value for it and whether it holds.

    Parameters
    ----------
    paper : str
        Seed number, ``"000"`` ... ``"003"``.
    claim : str
        What the paper states, in one line (with its figure/table/equation number).
    paper_value : float or bool
        The paper's number (or ``True`` for a qualitative claim).
    value : float or bool
        The toolkit's number, measured by running the paper's setup.
    comparison : {"abs", "rel", "max", "min", "true"}
        How the two are compared: ``abs``: ``|value - paper_value| <= tolerance``;
        ``rel``: ``|value - paper_value| <= tolerance * |paper_value|``; ``max``: ``value <=
        paper_value + tolerance`` (the paper gives an upper bound); ``min``: ``value >=
        paper_value - tolerance``; ``true``: ``bool(value)`` (qualitative).
    tolerance : float
        In the unit of the values (``abs``, ``max``, ``min``) or a fraction (``rel``).
    unit : str
        Unit of ``paper_value`` and ``value`` (``""`` if none).
    method : str
        How the toolkit's value was measured, in one sentence (the setup, the run).
    why : str
        Where the claim does not hold: why, in one sentence, with what was tried; else ``""``.
    figure : str
        File name of the figure written for this claim (relative to ``figures``), or ``""``.
    details : dict
        Any further numbers worth keeping in the JSON (per-channel values, ...).
    """

    paper: str
    claim: str
    paper_value: float | bool
    value: float | bool
    comparison: Comparison
    tolerance: float
    unit: str = ""
    method: str = ""
    why: str = ""
    figure: str = ""
    details: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.comparison not in ("abs", "rel", "max", "min", "true"):
            raise ValueError(f"Claim {self.claim!r}: comparison must be abs, rel, max, min or "
                             f"true, got {self.comparison!r}")
        if not (self.tolerance >= 0 and math.isfinite(self.tolerance)):
            raise ValueError(f"Claim {self.claim!r}: tolerance must be finite and >= 0, got "
                             f"{self.tolerance!r}")

    @property
    def holds(self) -> bool:
        """Whether the toolkit's value agrees with the paper's within the tolerance."""
        if self.comparison == "true":
            return bool(self.value)
        v, p = float(self.value), float(self.paper_value)
        if not math.isfinite(v):
            return False
        if self.comparison == "abs":
            return abs(v - p) <= self.tolerance
        if self.comparison == "rel":
            return abs(v - p) <= self.tolerance * abs(p)
        if self.comparison == "max":
            return v <= p + self.tolerance
        return v >= p - self.tolerance

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dictionary of every field and ``holds``."""
        return {**asdict(self), "holds": self.holds}
