"""CSV tables read with their line numbers (so that an error names the line and column), and
files written atomically.
"""

from __future__ import annotations

import csv
import math
import os
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .checks import _REQUIRED_COLUMNS, TrajectoryError


# ---------------------------------------------------------------------- CSV helpers
def _read_csv_table(path: Path) -> tuple[list[str], list[tuple[int, list[str]]]]:
    if not path.exists():
        raise TrajectoryError(f"{path}: no such file")
    if path.is_dir():
        raise TrajectoryError(f"{path}: is a directory, expected a CSV file")
    try:
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as exc:
        raise TrajectoryError(f"{path}: not a UTF-8 text file ({exc.reason})") from None
    lines = [ln for ln in text.splitlines()]
    reader = csv.reader(lines)
    header: list[str] | None = None
    rows: list[tuple[int, list[str]]] = []
    for lineno, row in enumerate(reader, start=1):
        if not row or all(not c.strip() for c in row) or row[0].lstrip().startswith("#"):
            continue
        if header is None:
            header = [c.strip() for c in row]
            continue
        rows.append((lineno, row))
    if header is None:
        raise TrajectoryError(f"{path}: empty file, expected a header line "
                              f"{','.join(_REQUIRED_COLUMNS)} and data rows")
    if not rows:
        raise TrajectoryError(f"{path}: header but no data rows")
    dup = {c for c in header if header.count(c) > 1}
    if dup:
        raise TrajectoryError(f"{path}: duplicate column name(s) {', '.join(sorted(dup))}")
    return header, rows


def _parse_numbers(path: Path, header: list[str], rows: list[tuple[int, list[str]]],
                   wanted: Sequence[str]) -> dict[str, np.ndarray]:
    idx = {c: header.index(c) for c in wanted}
    out = {c: np.empty(len(rows)) for c in wanted}
    for r, (lineno, row) in enumerate(rows):
        if len(row) < len(header):
            raise TrajectoryError(f"{path}: line {lineno}: {len(row)} fields, the header has "
                                  f"{len(header)}")
        for c, j in idx.items():
            cell = row[j].strip()
            try:
                out[c][r] = float(cell)
            except ValueError:
                raise TrajectoryError(f"{path}: line {lineno}, column {c!r}: {cell!r} is not a "
                                      "number") from None
            if not math.isfinite(out[c][r]):
                raise TrajectoryError(f"{path}: line {lineno}, column {c!r}: {cell!r} is not a "
                                      "finite number")
    return out


def atomic_write(path: str | os.PathLike[str], write: Any, mode: str = "w") -> Path:
    """Write a file through a temporary sibling and rename it into place.

    ``write(fh)`` fills the file; if it raises, nothing is left at ``path`` (and an existing
    file there is untouched). An ``OSError`` without a file name (a full disk) is raised again
    with ``path`` as its file name.

    Parameters
    ----------
    path : str or os.PathLike
        The file to write; its folder must exist. A device or pipe is written to directly.
    write : callable
        ``write(fh)``, given the open file.
    mode : str
        Mode of :func:`open`: ``"w"`` for text, ``"wb"`` for bytes.

    Returns
    -------
    Path
        ``path``.
    """
    path = Path(path)
    if path.parent and not path.parent.exists():
        raise FileNotFoundError(f"{path}: the folder {path.parent} does not exist")
    if path.exists() and not path.is_file() and not path.is_dir():
        # a device or a pipe (/dev/stdout, /dev/full): write to it, never rename over it
        try:
            with open(path, mode) as fh:
                write(fh)
        except OSError as exc:
            if not exc.filename:
                raise OSError(exc.errno, f"cannot write it: {exc.strerror or exc}",
                              str(path)) from None
            raise
        return path
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent or ".")
    try:
        with os.fdopen(fd, mode) as fh:
            write(fh)
        # mkstemp creates the file 0600; give it the permissions a plain open() would
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException as exc:
        if os.path.exists(tmp):
            os.unlink(tmp)
        if isinstance(exc, OSError) and not exc.filename:
            # a write that failed (a full disk) names no file: name the one being written
            raise OSError(exc.errno, f"cannot write it: {exc.strerror or exc}",
                          str(path)) from None
        raise
    return path
