"""The interface every cueing algorithm offers to the harness, the tuner and the exporter."""

from __future__ import annotations

import copy
import functools
import os
from abc import ABC, abstractmethod
from collections.abc import Mapping
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from .._toml import tomllib
from ..perception.base import PerceptionModel
from ..platforms.base import Platform, PlatformCommand, PlatformState
from ..signals import Sample

__all__ = ["CueingAlgorithm", "ConfigError", "merge_parameters", "read_config",
           "platform_fingerprint", "find_tuned", "TunedLookup", "check_config_platform"]


class ConfigError(ValueError):
    """A bad algorithm parameter or configuration file; the message names the key."""


def merge_parameters(defaults: Mapping[str, Any], overrides: Mapping[str, Any] | None,
                     where: str = "") -> dict[str, Any]:
    """``defaults`` updated by ``overrides``, recursively; an unknown key is an error.

    Parameters
    ----------
    defaults : mapping
        The full parameter table with its default values (nested tables allowed); not changed.
    overrides : mapping or None
        Values to change, a subset of the keys of ``defaults`` (nested the same way).
    where : str
        Dotted key of the table being merged, for error messages (``""`` at the top).

    Raises
    ------
    ConfigError
        Naming the dotted key (``x.hp_omega``) that the defaults do not have, or a table given
        where a value is expected (and the reverse).
    """
    out = copy.deepcopy(dict(defaults))
    for key, value in (overrides or {}).items():
        dotted = f"{where}.{key}" if where else str(key)
        if key not in out:
            if not out:
                raise ConfigError(f"unknown parameter {dotted!r}: "
                                  f"{'the table ' + repr(where) if where else 'this algorithm'}"
                                  " has no parameters")
            raise ConfigError(f"unknown parameter {dotted!r}; expected one of "
                              f"{', '.join(sorted(out))}")
        if isinstance(out[key], Mapping):
            if not isinstance(value, Mapping):
                raise ConfigError(f"parameter {dotted!r} is a table of "
                                  f"{', '.join(sorted(out[key]))}, got {value!r}")
            out[key] = merge_parameters(out[key], value, dotted)
        else:
            if isinstance(value, Mapping):
                raise ConfigError(f"parameter {dotted!r} is a value, got a table")
            out[key] = value
    return out


def read_config(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Read an algorithm configuration: TOML, or the JSON/TOML written by the exporter.

    A document with a ``parameters`` table (an export) yields that table; otherwise the whole
    document is the parameter table.

    Parameters
    ----------
    path : str or os.PathLike
        A ``.json`` file (read as JSON) or any other (read as TOML).

    Raises
    ------
    ConfigError
        If the file is missing, does not parse, or is not a table.
    """
    import json

    path = Path(path)
    if not path.exists():
        raise ConfigError(f"{path}: no such configuration file")
    try:
        if path.suffix.lower() == ".json":
            doc = json.loads(path.read_text())
        else:
            doc = tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, json.JSONDecodeError) as exc:
        raise ConfigError(f"{path}: not valid {path.suffix.lstrip('.').upper()}: {exc}") from None
    if not isinstance(doc, dict):
        raise ConfigError(f"{path}: expected a table of parameters")
    return dict(doc.get("parameters", doc))


class CueingAlgorithm(ABC):
    """Maps vehicle motion to a platform command, one step at a time.

    Subclasses set :attr:`name`, :meth:`default_parameters` and :meth:`step`, and validate their
    parameters in :meth:`_configure` (reject bad values with :class:`ConfigError` naming the key).

    Parameters
    ----------
    platform : Platform
        The platform it drives; only its published limits, geometry and linearisation are used.
    dt : float
        Control step, s.
    perception : PerceptionModel, optional
        The perception model (the MPC optimises in its terms; filters ignore it).
    parameters : dict, optional
        Overrides of :meth:`default_parameters` (nested tables, SI units).

    Attributes
    ----------
    requires : tuple of str
        Optional trajectory columns the algorithm needs (``attitude``, ``beta``, ...).
    preview_samples : int
        How many samples of preview (current one included) it wants; 0 for none.
    """

    name: ClassVar[str] = ""
    description: ClassVar[str] = ""
    requires: ClassVar[tuple[str, ...]] = ()
    preview_samples: int = 0

    def __init__(self, platform: Platform, dt: float = 0.01,
                 perception: PerceptionModel | None = None,
                 parameters: Mapping[str, Any] | None = None) -> None:
        if not dt > 0:
            raise ConfigError(f"{self.name}: dt must be positive, got {dt!r}")
        self.platform = platform
        self.dt = float(dt)
        self.perception = perception
        self._parameters = merge_parameters(self.default_parameters(), parameters)
        self._configure(self._parameters)

    @classmethod
    @abstractmethod
    def default_parameters(cls) -> dict[str, Any]:
        """The parameter table with its default values (SI)."""

    def _configure(self, parameters: dict[str, Any]) -> None:  # noqa: B027 - optional hook
        """Validate ``parameters`` and build internal state (filters, QP...)."""

    @property
    def parameters(self) -> dict[str, Any]:
        """A copy of the parameter table, the plain dict the tuner changes and the exporter
        writes."""
        return copy.deepcopy(self._parameters)

    def reset(self, initial: Sample, state: PlatformState) -> None:  # noqa: B027
        """Start in trim on the first sample, from the platform's state.

        Parameters
        ----------
        initial : Sample
            The first reference sample.
        state : PlatformState
            The platform's state before the first step (normally at neutral).
        """

    @abstractmethod
    def step(self, sample: Sample, preview: np.ndarray | None,
             state: PlatformState) -> PlatformCommand:
        """One control step.

        Parameters
        ----------
        sample : Sample
            The current reference.
        preview : ndarray, shape (preview_samples, 6), or None
            Predicted reference rows from the current sample on (oracle, hold or decay; see
            :func:`mpc_cueing.harness.make_preview`), full specific force with gravity.
        state : PlatformState
            The achieved platform state after the previous step.
        """

    def diagnostics(self) -> dict[str, Any]:
        """Counters for the metrics (fallbacks, iterations...); empty by default."""
        return {}

    def to_dict(self) -> dict[str, Any]:
        """``{"algorithm": name, "parameters": {...}}``."""
        return {"algorithm": self.name, "parameters": self.parameters}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], platform: Platform, dt: float = 0.01,
                  perception: PerceptionModel | None = None) -> CueingAlgorithm:
        """Inverse of :meth:`to_dict` (also accepts an export document).

        Parameters
        ----------
        d : mapping
            ``{"algorithm": name, "parameters": {...}}``; a missing ``algorithm`` means this
            class, missing ``parameters`` the defaults.
        platform : Platform
            The platform it drives.
        dt : float
            Control step, s.
        perception : PerceptionModel, optional
            The perception model (the MPC optimises in its terms; filters ignore it).

        Raises
        ------
        ConfigError
            If the document names another algorithm.
        """
        name = d.get("algorithm", cls.name)
        if name != cls.name:
            raise ConfigError(f"the document is for algorithm {name!r}, not {cls.name!r}")
        return cls(platform, dt, perception, d.get("parameters", {}))

    @classmethod
    def from_config(cls, path: str | os.PathLike[str], platform: Platform, dt: float = 0.01,
                    perception: PerceptionModel | None = None) -> CueingAlgorithm:
        """Build from a ``--config`` file (TOML or an export).

        Parameters
        ----------
        path : str or os.PathLike
            The configuration file (see :func:`read_config`).
        platform : Platform
            The platform it drives.
        dt : float
            Control step, s.
        perception : PerceptionModel, optional
            The perception model (the MPC optimises in its terms; filters ignore it).

        Raises
        ------
        ConfigError
            Prefixed by the file name.
        """
        try:
            return cls(platform, dt, perception, read_config(path))
        except ConfigError as exc:
            raise ConfigError(f"{path}: {exc}") from None


# ---------------------------------------------------------------------- tuned tables
def _canonical(value: Any) -> Any:
    """Plain data with every float at 12 significant digits (a TOML round trip is exact, but
    a table typed from a datasheet need not be)."""
    if isinstance(value, Mapping):
        return {str(k): _canonical(v) for k, v in sorted(value.items())}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_canonical(v) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, float, np.integer, np.floating)):
        return float(f"{float(value):.12g}")
    return value


def platform_fingerprint(platform: Platform) -> str:
    """A hash of everything in the platform's file but its name: kind, head position,
    neutral position, every limit and the actuator geometry.

    Two platforms with one fingerprint move the same way under the same commands, so
    parameters tuned for one are valid for the other; a copy of a preset edited but still
    called by the preset's name gets another fingerprint.

    Parameters
    ----------
    platform : Platform
        The platform.

    Returns
    -------
    str
        ``"sha256:"`` and 16 hex digits.
    """
    import hashlib
    import json

    d = {k: v for k, v in platform.to_dict().items() if k not in ("name", "description")}
    text = json.dumps(_canonical(d), sort_keys=True, separators=(",", ":"))
    return "sha256:" + hashlib.sha256(text.encode()).hexdigest()[:16]


def _differences(a: Mapping[str, Any], b: Mapping[str, Any], where: str = "") -> list[str]:
    out = []
    for key in sorted(set(a) | set(b)):
        if key in ("name", "description"):
            continue
        dotted = f"{where}.{key}" if where else str(key)
        va, vb = a.get(key), b.get(key)
        if isinstance(va, Mapping) and isinstance(vb, Mapping):
            out += _differences(va, vb, dotted)
        elif _canonical(va) != _canonical(vb):
            out.append(dotted)
    return out


class TunedLookup:
    """The shipped tuned table for an algorithm on a platform, or why there is none.

    Each parameter is kept as the attribute of the same name.

    Parameters
    ----------
    document : dict or None
        The tuned-gains document (its ``parameters`` are the table), None when none applies.
    path : Traversable or None
        Its package-data file.
    reason : str
        Empty when a table applies or none exists for the platform's kind; otherwise why the
        table of the platform's name was not used (to be shown to the user).
    """

    __slots__ = ("document", "path", "reason")

    def __init__(self, document: dict[str, Any] | None, path: Any, reason: str = "") -> None:
        self.document = document
        self.path = path
        self.reason = reason

    @property
    def parameters(self) -> dict[str, Any] | None:
        """A copy of the tuned parameter table, or None."""
        if self.document is None or not isinstance(self.document.get("parameters"), dict):
            return None
        return copy.deepcopy(self.document["parameters"])


@functools.cache
def _shipped(algorithm: str) -> tuple[tuple[Any, dict[str, Any]], ...]:
    import json
    from importlib import resources

    out: list[tuple[Any, dict[str, Any]]] = []
    try:
        folder = resources.files("mpc_cueing") / "tuned"
        files = sorted(folder.iterdir(), key=lambda f: f.name)
    except (OSError, ModuleNotFoundError):
        return ()
    for f in files:
        if not f.name.endswith(f"-{algorithm}.json"):
            continue
        try:
            doc = json.loads(f.read_text())
        except (OSError, ValueError):
            continue
        if isinstance(doc, dict) and doc.get("algorithm") == algorithm:
            out.append((f, doc))
    return tuple(out)


def find_tuned(algorithm: str, platform: Platform) -> TunedLookup:
    """The shipped tuned table (``mpc_cueing/tuned/<preset>-<algorithm>.json``) whose platform
    fingerprint (:func:`platform_fingerprint`) is ``platform``'s, whatever its name.

    The one lookup of shipped tables: the classical washout's defaults and the exporter use
    it. A platform called like a preset but edited (a smaller rig saved from
    ``mpc-cueing platform show hexapod`` and changed) gets no table, and
    :attr:`TunedLookup.reason` names the keys that differ.

    Parameters
    ----------
    algorithm : str
        Registry name of the algorithm (``classical``, ...).
    platform : Platform
        The platform the table must have been tuned for.
    """
    fp = platform_fingerprint(platform)
    named = None
    for path, doc in _shipped(algorithm):
        if doc.get("platform_fingerprint") == fp:
            return TunedLookup(copy.deepcopy(doc), path)
        if doc.get("platform") == getattr(platform, "name", None):
            named = (path, doc)
    if named is None:
        return TunedLookup(None, None)
    key = (algorithm, fp, platform.name)
    if key not in _REASONS:
        _REASONS[key] = _mismatch_reason(algorithm, platform, *named)
    return TunedLookup(None, None, _REASONS[key])


#: Why a table was not used, by (algorithm, fingerprint, name): the tuner builds the algorithm
#: thousands of times on one platform, and the reason reads the preset's file.
_REASONS: dict[tuple[str, str, str], str] = {}


def _mismatch_reason(algorithm: str, platform: Platform, path: Any,
                     doc: Mapping[str, Any]) -> str:
    reason = (f"the shipped tuned {algorithm} parameters {path.name} are for the preset "
              f"{doc.get('platform')!r}, and platform {platform.name!r} differs from it")
    try:
        from ..platforms import load_platform

        diff = _differences(load_platform(str(doc.get("platform"))).to_dict(),
                            platform.to_dict())
        if diff:
            reason += " in " + ", ".join(diff[:6]) + (", ..." if len(diff) > 6 else "")
    except Exception:  # noqa: BLE001 - the reason is only a message
        pass
    reason += ("; using the parameters derived from its own limits instead (`mpc-cueing tune "
               "--platform FILE.toml` tunes them for it)")
    return reason


def check_config_platform(doc: Mapping[str, Any], platform: Platform, where: str) -> None:
    """Refuse an export document tuned for another platform than ``platform``.

    A document names its platform and (since the fingerprint exists) the platform's
    :func:`platform_fingerprint`; one without either (a plain parameter table) is accepted.

    Parameters
    ----------
    doc : mapping
        The export document (its ``platform`` and ``platform_fingerprint``).
    platform : Platform
        The platform it is about to be used on.
    where : str
        The document's file name, for the error message.

    Raises
    ------
    ConfigError
        Naming both platforms.
    """
    name = doc.get("platform")
    fp = doc.get("platform_fingerprint")
    if name is None and fp is None:
        return
    mine = platform_fingerprint(platform)
    if fp is not None and fp == mine:
        return
    if fp is None and name == platform.name:
        return
    if name == platform.name:
        other = f"another platform called {name!r} (its geometry or limits differ)"
    else:
        other = f"platform {name!r}"
    raise ConfigError(f"{where}: tuned for {other}, not for {platform.name!r} "
                      f"({platform.kind}); tune for this platform (mpc-cueing tune), or pass "
                      "--allow-other-platform to use the parameters anyway")
