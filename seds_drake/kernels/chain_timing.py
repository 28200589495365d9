"""Compiled loops that call each chain-dynamics kernel once per state, for timing them.

``seds-drake bench dynamics`` times the kernels of :mod:`seds_drake.kernels.chain`
as other compiled code calls them (no argument unboxing or result boxing
per call): each loop evaluates one kernel at the states ``Q, V, A`` (one per
row) and returns a checksum, the sum of the first entry of every result.
All take ``(params, dof, gravity, Q, V, A)``.
"""

from __future__ import annotations

from seds_drake.kernels import cache_keyed_on, chain, jit
from seds_drake.kernels.chain import bias_term, gravity_term, inverse_dynamics, mass_matrix

__all__ = [
    "bias_term_loop",
    "gravity_loop",
    "inverse_dynamics_gravity_loop",
    "inverse_dynamics_loop",
    "mass_matrix_loop",
]


@jit
def gravity_loop(params, dof, g, Q, V, A):
    s = 0.0
    for i in range(Q.shape[0]):
        s += gravity_term(params, dof, g, Q[i])[0]
    return s


@jit
def mass_matrix_loop(params, dof, g, Q, V, A):
    s = 0.0
    for i in range(Q.shape[0]):
        s += mass_matrix(params, dof, Q[i])[0, 0]
    return s


@jit
def bias_term_loop(params, dof, g, Q, V, A):
    s = 0.0
    for i in range(Q.shape[0]):
        s += bias_term(params, dof, Q[i], V[i])[0]
    return s


@jit
def inverse_dynamics_loop(params, dof, g, Q, V, A):
    s = 0.0
    for i in range(Q.shape[0]):
        s += inverse_dynamics(params, dof, g, Q[i], V[i], A[i], False)[0]
    return s


@jit
def inverse_dynamics_gravity_loop(params, dof, g, Q, V, A):
    s = 0.0
    for i in range(Q.shape[0]):
        s += inverse_dynamics(params, dof, g, Q[i], V[i], A[i], True)[0]
    return s


cache_keyed_on(
    (
        gravity_loop,
        mass_matrix_loop,
        bias_term_loop,
        inverse_dynamics_loop,
        inverse_dynamics_gravity_loop,
    ),
    chain,
)
