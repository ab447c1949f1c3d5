"""TUM trajectory files: one pose a line, ``t tx ty tz qx qy qz qw`` (t in seconds, q scalar LAST).

This is the format evo and the TUM RGB-D tools read; lines starting with '#' are comments.
Timestamps are written exactly from integer nanoseconds ("1600000000.005000000"), so
``read_tum_ns(write_tum(...))`` gives back the same integers.
"""
from __future__ import annotations

from decimal import Decimal, InvalidOperation
from pathlib import Path

import numpy as np

__all__ = ["write_tum", "read_tum", "read_tum_ns", "format_ns"]

HEADER = "# timestamp tx ty tz qx qy qz qw"


def format_ns(t_ns: int) -> str:
    """Integer ns as exact decimal seconds (negative times keep their sign on the whole value)."""
    t = int(t_ns)
    sign, t = ("-", -t) if t < 0 else ("", t)
    return f"{sign}{t // 10**9}.{t % 10**9:09d}"


def write_tum(path, t_ns, q_wxyz, position=None) -> Path:
    """Write poses (q wxyz body-to-world; position (N, 3) in m, zeros when None). Returns the path."""
    path = Path(path)
    t = np.asarray(t_ns)
    if not np.issubdtype(t.dtype, np.integer):
        raise ValueError("write_tum: t_ns must be integer nanoseconds")
    q = np.asarray(q_wxyz, dtype=float).reshape(-1, 4)
    p = np.zeros((len(q), 3)) if position is None else np.asarray(position, dtype=float).reshape(-1, 3)
    if not (len(t) == len(q) == len(p)):
        raise ValueError(f"write_tum: {len(t)} timestamps, {len(q)} quaternions, {len(p)} positions")
    xyzw = q[:, [1, 2, 3, 0]]
    # one %-format per row: '%r' of a float is its repr, the shortest string that reads back exactly
    row = "%s" + " %r" * 7
    lines = [HEADER, *(row % (format_ns(ti), *pi, *qi) for ti, pi, qi in zip(t.tolist(), p.tolist(), xyzw.tolist()))]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def _rows(path) -> list[tuple[int, list[str]]]:
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: TUM file not found")
    rows = []
    for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        cells = s.replace(",", " ").split()
        if len(cells) != 8:
            raise ValueError(f"{path}: line {n}: expected 8 values 't tx ty tz qx qy qz qw', found {len(cells)}")
        rows.append((n, cells))
    return rows


def _parse(path, ns: bool):
    rows = _rows(path)
    t = np.empty(len(rows), dtype=np.int64 if ns else float)
    v = np.empty((len(rows), 7))
    for i, (n, cells) in enumerate(rows):
        try:
            # Decimal keeps every digit of the seconds, so ns come back exactly.
            t[i] = int((Decimal(cells[0]) * 10**9).to_integral_value()) if ns else float(cells[0])
            v[i] = [float(c) for c in cells[1:]]
        except (ValueError, InvalidOperation, OverflowError):
            raise ValueError(f"{path}: line {n}: non-numeric value in {' '.join(cells)!r}") from None
    return t, v[:, :3].copy(), v[:, [6, 3, 4, 5]].copy()


def read_tum(path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t_s float64 (N,), position (N, 3), q_wxyz (N, 4))."""
    return _parse(path, ns=False)


def read_tum_ns(path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """As read_tum, with exact int64 nanosecond timestamps."""
    return _parse(path, ns=True)
