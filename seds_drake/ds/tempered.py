"""A fitted SEDS model evaluated with another gating temperature.

The gating temperature beta (``SEDS(temperature=beta)``, docs/design/motor-limits.md)
acts on the evaluation only: the weights are ``h_k ~ (pi_k N_k)^beta`` over the same
Gaussians, the stability conditions and the Lyapunov function are unchanged, and the
transitions between the Gaussians are 1 / beta times as wide.  So a run may evaluate a
model file with a temperature of its own (``ReachingConfig.temperature``) without
retraining: :func:`tempered` returns that model.
"""

from __future__ import annotations

import copy

from seds_drake.training.fit import as_temperature

__all__ = ["tempered"]


def tempered(model, temperature: float | None):
    """``model`` evaluated with the gating ``temperature`` in (0, 1] (None: as it is).

    Returns ``model`` itself when ``temperature`` is None or equals the model's
    own; else a copy with the same Gaussians and ``temperature`` set (the
    model is not changed).

    Raises
    ------
    ValueError
        Naming ``temperature`` when it is not a number in (0, 1].
    """
    if temperature is None:
        return model
    beta = as_temperature(temperature)
    if beta == as_temperature(model.temperature):
        return model
    out = copy.deepcopy(model)
    out.set_params(temperature=beta)
    return out
