"""TUM trajectory files: exact timestamps, q order, comments, errors."""
from __future__ import annotations

import numpy as np
import pytest

from hoverfuse.pyref.datasets import tum


def _data(n=25, seed=0):
    rng = np.random.default_rng(seed)
    t = 1_403_636_579_758_555_392 + np.cumsum(rng.integers(1, 60_000_000, n)).astype(np.int64)
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return t, q, rng.normal(size=(n, 3)) * 10.0 ** rng.integers(-8, 3, (n, 3))


def test_round_trip_exact(tmp_path):
    t, q, p = _data()
    path = tum.write_tum(tmp_path / "sub" / "est.tum", t, q, p)
    t2, p2, q2 = tum.read_tum_ns(path)
    assert t2.dtype == np.int64 and np.array_equal(t2, t)
    assert np.array_equal(p2, p) and np.array_equal(q2, q)
    ts, p3, q3 = tum.read_tum(path)
    assert np.allclose(ts, t / 1e9, rtol=0, atol=1e-6) and np.array_equal(q3, q)


def test_line_format_is_tum(tmp_path):
    t = np.array([1_600_000_000_005_000_000, 7], dtype=np.int64)
    q = np.array([[0.5, 0.5, -0.5, 0.5], [1.0, 0.0, 0.0, 0.0]])
    lines = tum.write_tum(tmp_path / "a.tum", t, q).read_text().splitlines()
    assert lines[0].startswith("#")
    assert lines[1].split() == ["1600000000.005000000", "0.0", "0.0", "0.0", "0.5", "-0.5", "0.5", "0.5"]
    assert lines[2].split()[0] == "0.000000007"
    assert tum.format_ns(-1_500_000_000) == "-1.500000000"


def test_foreign_files_comments_and_scientific_timestamps(tmp_path):
    path = tmp_path / "evo.txt"
    path.write_text("# written elsewhere\n\n1.6e9 1 2 3 0 0 0 1\n1600000000.25\t1 2 3 0 0 1 0\n")
    t, p, q = tum.read_tum_ns(path)
    assert t.tolist() == [1_600_000_000_000_000_000, 1_600_000_000_250_000_000]
    assert q.tolist() == [[1, 0, 0, 0], [0, 0, 0, 1]] and p[1].tolist() == [1, 2, 3]


def test_errors(tmp_path):
    bad = tmp_path / "bad.tum"
    bad.write_text("0.1 1 2 3 0 0 0 1\n0.2 1 2 3 0 0 1\n")
    with pytest.raises(ValueError, match="line 2: expected 8"):
        tum.read_tum(bad)
    bad.write_text("0.1 1 2 3 0 0 0 1\nx 1 2 3 0 0 0 1\n")
    with pytest.raises(ValueError, match="line 2: non-numeric"):
        tum.read_tum_ns(bad)
    with pytest.raises(FileNotFoundError):
        tum.read_tum(tmp_path / "missing.tum")
    with pytest.raises(ValueError, match="integer"):
        tum.write_tum(tmp_path / "f.tum", np.array([0.5]), np.array([[1.0, 0, 0, 0]]))
