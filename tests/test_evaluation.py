"""Reproduction metrics on rollouts from the demonstrations' starts."""

from __future__ import annotations

import numpy as np
import pytest

from seds_drake.data import Dataset
from seds_drake.ds.rollout import rollout
from seds_drake.ds.seds import random_stable_seds
from seds_drake.studies.evaluation import demo_starts, evaluate_model, rollouts_like_demos

DT = 0.05


@pytest.fixture(scope="module")
def model_and_own_rollouts():
    """Demonstrations that are the model's own Euler rollouts (step DT)."""
    model = random_stable_seds(2, 2, rng=1)
    starts = np.array([[1.0, 0.5], [-0.8, 0.9]])
    ro = rollout(model, starts, dt=DT, n_steps=30)
    n = ro.x.shape[1]
    x = ro.x.reshape(-1, 2)
    t = np.tile(np.arange(n) * DT, 2)
    idx = np.repeat([0, 1], n)
    return model, Dataset(x=x, x_dot=model.predict(x), demo_index=idx, t=t, q=None)


def test_demo_starts_splits_rows_by_demo(model_and_own_rollouts):
    _, ds = model_and_own_rollouts
    rows = demo_starts(ds)
    assert len(rows) == 2
    np.testing.assert_array_equal(np.concatenate(rows), np.arange(len(ds.x)))
    assert all(np.all(ds.demo_index[r] == i) for i, r in enumerate(rows))


def test_rollouts_like_demos_reproduce_the_models_own_rollouts(model_and_own_rollouts):
    model, ds = model_and_own_rollouts
    reps = rollouts_like_demos(model, ds, dt=DT)
    for r, rep in zip(demo_starts(ds), reps, strict=True):
        assert rep.shape == ds.x[r].shape
        np.testing.assert_allclose(rep, ds.x[r], atol=1e-12)


def test_evaluate_model_scores_the_true_model_best(model_and_own_rollouts):
    model, ds = model_and_own_rollouts
    own = evaluate_model(model, ds)
    assert set(own) == {"mse", "direction_error", "dtw", "velocity_rmse"}
    # The velocities are the model's own; the rollouts (1 ms steps) differ from
    # the coarse-step demonstrations only by Euler's error.
    assert own["mse"] < 1e-20 and own["direction_error"] < 1e-12, own
    other = evaluate_model(random_stable_seds(2, 2, rng=7), ds)
    assert other["mse"] > 1e-4, other
    assert own["dtw"] < 0.5 * other["dtw"], (own, other)
