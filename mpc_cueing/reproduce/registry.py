"""The reproduced papers: number -> the module that runs its setup, imported on first use.

A paper module exposes ``claims(quick: bool = False, figures: Path | None = None) ->
list[Claim]`` (:mod:`mpc_cueing.reproduce.claims`). Importing is lazy so that ``mpc-cueing
--help`` and a run of one paper do not pay for the others' imports.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Sequence
from pathlib import Path
from types import ModuleType

from .claims import Claim

__all__ = ["PAPERS", "paper_numbers", "load_paper", "claims_of", "parse_papers"]

#: Seed number -> module (dotted path) with its ``claims`` function.
PAPERS: dict[str, str] = {
    "000": "mpc_cueing.reproduce.paper000",
    "001": "mpc_cueing.reproduce.paper001",
    "002": "mpc_cueing.reproduce.paper002",
    "003": "mpc_cueing.reproduce.paper003",
}

ClaimsFunction = Callable[..., list[Claim]]


def paper_numbers() -> list[str]:
    """The registered seed numbers, in order."""
    return sorted(PAPERS)


def load_paper(number: str) -> ModuleType:
    """The module of paper ``number``, imported now.

    Parameters
    ----------
    number : str
        Seed number, ``"000"`` ... (``"0"`` is read as ``"000"``).

    Raises
    ------
    ValueError
        For a number that is not registered (listing the registered ones).
    """
    key = _normalise(number)
    if key not in PAPERS:
        raise ValueError(f"--paper: unknown paper {number!r}; registered: "
                         f"{', '.join(paper_numbers())}")
    return importlib.import_module(PAPERS[key])


def claims_of(number: str, quick: bool = False, figures: Path | None = None) -> list[Claim]:
    """Run paper ``number``'s reproduction and return its claim rows.

    Parameters
    ----------
    number : str
        Seed number.
    quick : bool
        The quick form (shorter runs, the same comparisons).
    figures : Path, optional
        Directory for the paper's figures.
    """
    mod = load_paper(number)
    fn: ClaimsFunction = mod.claims
    return list(fn(quick=quick, figures=figures))


def _normalise(number: str) -> str:
    s = str(number).strip()
    return s.zfill(3) if s.isdigit() else s


def parse_papers(spec: str | Sequence[str] | None) -> list[str]:
    """The papers a ``--paper N[,N]`` option asks for.

    Parameters
    ----------
    spec : str or sequence of str or None
        ``"000,001"`` or a list of such strings; None for every registered paper.

    Raises
    ------
    ValueError
        For an unknown or empty entry, naming it.
    """
    if spec is None:
        return paper_numbers()
    parts = spec.split(",") if isinstance(spec, str) else [p for s in spec for p in
                                                           str(s).split(",")]
    out: list[str] = []
    for part in parts:
        key = _normalise(part)
        if not key:
            raise ValueError(f"--paper: empty entry in {spec!r}; expected numbers like 000,001")
        if key not in PAPERS:
            raise ValueError(f"--paper: unknown paper {part.strip()!r}; registered: "
                             f"{', '.join(paper_numbers())}")
        if key not in out:
            out.append(key)
    return out
