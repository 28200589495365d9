"""LinkFriction against its closed form, and its validation."""

from __future__ import annotations

import numpy as np
import pytest
from seds_drake.systems.link_friction import LinkFriction


def test_friction_closed_form_and_port():
    system = LinkFriction([0.5, 0.1], [1.0, 0.2], n=2, smoothing=0.05)
    ctx = system.CreateDefaultContext()
    v = np.array([0.3, -0.02])
    system.get_link_state_input_port().FixValue(ctx, np.r_[0.1, 0.2, v])
    expected = -np.array([0.5, 0.1]) * v - np.array([1.0, 0.2]) * np.tanh(v / 0.05)
    np.testing.assert_allclose(system.get_generalized_force_output_port().Eval(ctx), expected)
    # Friction always opposes motion.
    assert np.all(expected * v < 0)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"viscous": -1.0, "coulomb": 0.0}, "viscous"),
        ({"viscous": 0.0, "coulomb": np.nan}, "coulomb"),
        ({"viscous": 0.0, "coulomb": 0.0, "smoothing": 0.0}, "smoothing"),
    ],
)
def test_bad_parameters(kwargs, match):
    with pytest.raises(ValueError, match=match):
        LinkFriction(n=3, **kwargs)
