"""Metrics against brute-force loops and closed forms."""

from __future__ import annotations

import numpy as np
import pytest

from seds_drake.data import Dataset
from seds_drake.studies.metrics import (
    cosine_direction_error,
    direction_error,
    dtw,
    mse,
    reproduction_metrics,
    velocity_rmse,
)


def _dtw_loop(a, b):
    """Textbook O(nm) dynamic programme on the full matrix."""
    n, m = len(a), len(b)
    r = np.full((n + 1, m + 1), np.inf)
    r[0, 0] = 0.0
    for i in range(1, n + 1):
        for j in range(1, m + 1):
            c = sum((a[i - 1][k] - b[j - 1][k]) ** 2 for k in range(len(a[0])))
            r[i, j] = c + min(r[i - 1, j], r[i, j - 1], r[i - 1, j - 1])
    return float(np.sqrt(r[n, m]))


def _all_warping_paths(n, m):
    """Every monotone path (0,0) -> (n-1,m-1) with steps (1,0), (0,1), (1,1)."""
    def extend(path):
        i, j = path[-1]
        if (i, j) == (n - 1, m - 1):
            yield path
            return
        for di, dj in ((1, 0), (0, 1), (1, 1)):
            if i + di < n and j + dj < m:
                yield from extend(path + [(i + di, j + dj)])
    yield from extend([(0, 0)])


def test_dtw_equals_enumeration_of_all_paths():
    rng = np.random.default_rng(1)
    for n, m in ((1, 1), (1, 4), (3, 2), (4, 4), (5, 3)):
        a, b = rng.normal(size=(n, 2)), rng.normal(size=(m, 2))
        best = min(
            sum(float(np.sum((a[i] - b[j]) ** 2)) for i, j in path)
            for path in _all_warping_paths(n, m)
        )
        assert dtw(a, b) == pytest.approx(np.sqrt(best), rel=1e-12)


def test_dtw_equals_full_matrix_loop_and_is_symmetric():
    rng = np.random.default_rng(2)
    for n, m in ((17, 30), (40, 9), (25, 25)):
        a, b = rng.normal(size=(n, 3)), rng.normal(size=(m, 3))
        ref = _dtw_loop(a.tolist(), b.tolist())
        assert dtw(a, b) == pytest.approx(ref, rel=1e-12)
        assert dtw(b, a) == pytest.approx(ref, rel=1e-12)


def test_dtw_closed_forms():
    a = np.linspace(0, 1, 50)[:, None] * np.array([[1.0, 2.0]])
    assert dtw(a, a) == 0.0
    # A resampled copy with repeated samples costs nothing: warping absorbs the repeats.
    assert dtw(a, np.repeat(a, 3, axis=0)) == 0.0
    # A constant offset c on equal-length series: the diagonal costs n c^2 and is optimal.
    off = np.array([0.0, 0.0, 0.3])
    b = np.zeros((4, 3))
    assert dtw(b, b + off) == pytest.approx(np.sqrt(4 * 0.09))


def test_mse_and_rmse_against_loops():
    rng = np.random.default_rng(3)
    a, b = rng.normal(size=(60, 3)), rng.normal(size=(60, 3))
    ref_mse = sum(sum((a[i, k] - b[i, k]) ** 2 for k in range(3)) for i in range(60)) / 60
    assert mse(a, b) == pytest.approx(ref_mse, rel=1e-12)
    ref_rmse = np.mean([np.sqrt(sum((a[i, k] - b[i, k]) ** 2 for i in range(60)) / 60)
                        for k in range(3)])
    assert velocity_rmse(a, b) == pytest.approx(ref_rmse, rel=1e-12)
    assert velocity_rmse(a[:, :1], b[:, :1]) == pytest.approx(np.sqrt(mse(a[:, :1], b[:, :1])))


def test_direction_errors_closed_forms():
    e = np.eye(3)
    assert direction_error(e, e) == pytest.approx(0.0, abs=1e-12)
    assert direction_error(e, -e) == pytest.approx(4.0)
    assert direction_error(e, np.roll(e, 1, axis=1)) == pytest.approx(1.0)
    assert cosine_direction_error(e, -e) == pytest.approx(2.0)
    assert cosine_direction_error(e, np.roll(e, 1, axis=1)) == pytest.approx(1.0)
    # 60 degrees apart, scaled: cos = 1/2 regardless of lengths.
    a = np.array([[2.0, 0.0]])
    b = 7.0 * np.array([[0.5, np.sqrt(3) / 2]])
    assert direction_error(a, b) == pytest.approx(0.25)
    assert cosine_direction_error(a, b) == pytest.approx(0.5)
    # A zero prediction has cosine 0 (eps of 4.45).
    assert direction_error(a, np.zeros_like(a)) == pytest.approx(1.0)
    assert direction_error(a, np.zeros_like(a), eps=0.0) == pytest.approx(1.0)


def test_direction_error_against_loop():
    rng = np.random.default_rng(4)
    a, b = rng.normal(size=(30, 3)), rng.normal(size=(30, 3))
    eps = 1e-3
    ref = np.mean([(1 - a[i] @ b[i] / (np.linalg.norm(a[i]) * np.linalg.norm(b[i]) + eps)) ** 2
                   for i in range(30)])
    assert direction_error(a, b, eps=eps) == pytest.approx(ref, rel=1e-12)


@pytest.mark.parametrize("fn", [mse, direction_error, cosine_direction_error, velocity_rmse])
def test_bad_input(fn):
    a = np.ones((5, 2))
    with pytest.raises(ValueError, match="same shape"):
        fn(a, np.ones((5, 3)))
    with pytest.raises(ValueError, match="2-D"):
        fn(np.ones(5), np.ones(5))
    bad = a.copy()
    bad[2, 1] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        fn(a, bad)
    with pytest.raises(ValueError, match="y_true needs at least 1 sample, got 0"):
        fn(np.ones((0, 2)), np.ones((0, 2)))


def test_dtw_bad_input():
    with pytest.raises(ValueError, match="columns"):
        dtw(np.ones((3, 2)), np.ones((3, 3)))
    with pytest.raises(ValueError, match="a needs at least 1 sample, got 0"):
        dtw(np.ones((0, 2)), np.ones((3, 2)))
    with pytest.raises(ValueError, match="NaN"):
        dtw(np.array([[np.inf, 0.0]]), np.ones((3, 2)))


def test_reproduction_metrics():
    rng = np.random.default_rng(5)
    x = rng.normal(size=(20, 2))
    demo_index = np.repeat([0, 1], 10)
    ds = Dataset(x=x, x_dot=-x, demo_index=demo_index, t=np.tile(np.arange(10.0), 2))
    out = reproduction_metrics(lambda p: -p, ds, rollouts=[x[:10], x[10:] + 1.0])
    assert out["mse"] == 0.0 and out["velocity_rmse"] == 0.0
    assert out["direction_error"] == pytest.approx(0.0, abs=1e-12)
    assert out["dtw_per_demo"][0] == 0.0
    assert out["dtw_per_demo"][1] == pytest.approx(dtw(x[10:], x[10:] + 1.0))
    assert out["n_samples"] == 20
    with pytest.raises(ValueError, match="rollouts"):
        reproduction_metrics(lambda p: -p, ds, rollouts=[x])
    with pytest.raises(ValueError, match="shape"):
        reproduction_metrics(lambda p: p[:, :1], ds)
