"""Cartesian-to-joint reference mapping with a damped least-squares inverse (thesis 5.2.1).

The motion generator gives Cartesian references x' (and x'', x''', x''''),
the ESP controller wants joint references.  This module holds the math of
(5.1)-(5.6), with no Drake in it:

- the damped least-squares (DLS) pseudo-inverse ``J# = J^T Z^-1`` with
  ``Z = J J^T + eps I`` (5.2 and its footnote) and its first three time
  derivatives (5.4)-(5.5), the third being our extension for the snap level;
- the task-space mapping (5.1), extended to snap;
- the null-space terms (5.3), extended to snap;
- the null-space PD (5.6).

The inverse derivatives and the mapping run as compiled kernels
(:mod:`seds_drake.kernels.mapping`; one Cholesky factor of ``Z`` for all
orders); the numpy functions are their independent reference.

Time derivatives of J enter as a sequence ``[J, J', J'', J''']``; they are
derivatives along the *measured* link motion (see
:mod:`seds_drake.arm.kinematics`).  Matrices are ``(m, n)`` with ``m = 3``
(position task) or ``m = 6`` (full pose, Drake's spatial order
[angular; translational]) and ``n`` joints.

On (5.3): differentiating ``q'_ref = q'_d + N q'_null`` with
``N = I - J# J`` gives ``N' = -(J#' J + J# J')`` and
``N'' = -(J#'' J + 2 J#' J' + J# J'')``.  The thesis's printed (5.3b) and
(5.3c) are exactly these (its (5.3c) lists ``J#' J'`` twice, which is the
``2 J#' J'`` term), so they are implemented as printed; the snap level adds
``3 N' q'''_null + 3 N'' q''_null + N''' q'_null`` with
``N''' = -(J#''' J + 3 J#'' J' + 3 J#' J'' + J# J''')``.

On (5.1): the thesis's (5.1b)-(5.1c) are *not* the time derivatives of
(5.1a) for a redundant arm.  They are the minimum-norm solutions of the
differentiated task equation ``x^(k+1) = sum_m C(k, m) J^(m) q^(k+1-m)``,
i.e. ``J# x''`` minus the velocity-product terms, whereas
``d/dt (J# x') = J# x'' + J#' x'`` also contains the null-space component
``(I - J# J) J'^T Z^-1 x'``.  Both are consistent in task space.  ``form=
"thesis"`` (the default) implements (5.1); ``form="derivative"`` gives the
exact time derivatives of ``q'_ref = J# x' + N q'_null`` along the measured
motion, so that every order is the derivative of the one below.
"""

from __future__ import annotations

from collections.abc import Sequence
from math import comb

import numpy as np

from seds_drake.core.constants import DLS_EPSILON
from seds_drake.core.validation import as_array, as_choice, as_number, as_positive, as_vector
from seds_drake.kernels.mapping import dls_inverse_derivatives, map_references

__all__ = [
    "FORMS",
    "dls_pseudo_inverse",
    "dls_pseudo_inverse_derivatives",
    "null_space_projector_derivatives",
    "map_cartesian_references",
    "map_task_references",
    "null_space_pd",
    "weighted_dls_inverse",
    "joint_limit_weights",
]

#: The two supported forms of the task-space mapping (see the module docstring).
FORMS = ("thesis", "derivative")

MAX_ORDER = 4

# The binomial coefficients C(k, m) of the compiled kernels, (MAX_ORDER, MAX_ORDER).
_BINOM = np.array([[float(comb(k, m)) for m in range(MAX_ORDER)] for k in range(MAX_ORDER)])


def _epsilon(epsilon: float) -> float:
    return as_positive(epsilon, "DLS damping epsilon")


def _jacobians(J_derivatives: Sequence[np.ndarray]) -> list[np.ndarray]:
    """``[J, J', ...]``: 1 to MAX_ORDER real finite (m, n) arrays of one shape, m, n >= 1."""
    if len(J_derivatives) < 1 or len(J_derivatives) > MAX_ORDER:
        raise ValueError(
            f"expected 1 to {MAX_ORDER} Jacobian derivatives [J, J', ...], got {len(J_derivatives)}"
        )
    J = as_array(J_derivatives[0], "Jacobian derivative 0", ndim=2)
    if J.shape[0] < 1 or J.shape[1] < 1:
        raise ValueError(f"Jacobian must be non-empty, got shape {J.shape}")
    return [J] + [
        as_array(Jk, f"Jacobian derivative {k}", J.shape)
        for k, Jk in enumerate(J_derivatives[1:], start=1)
    ]


def _vectors(name: str, vectors: Sequence[np.ndarray], size: int) -> list[np.ndarray]:
    return [as_vector(v, size, f"{name}[{k}]") for k, v in enumerate(vectors)]


def dls_pseudo_inverse(J: np.ndarray, epsilon: float = DLS_EPSILON) -> np.ndarray:
    """Damped least-squares right inverse ``J# = J^T (J J^T + eps I)^-1`` (5.2, footnote).

    Parameters
    ----------
    J : array of shape (m, n)
        Task Jacobian.
    epsilon : float
        Damping, > 0.  The thesis uses 1e-4.

    Returns
    -------
    J_pinv : array of shape (n, m)
    """
    return dls_pseudo_inverse_derivatives([J], epsilon)[0]


def _weights(weights: np.ndarray, n: int) -> np.ndarray:
    weights = as_vector(weights, n, "weights")
    if not (np.all(weights > 0.0) and np.all(weights <= 1.0)):
        raise ValueError(f"weights must lie in (0, 1], got {weights}")
    return weights


def weighted_dls_inverse(
    J: np.ndarray, weights: np.ndarray, epsilon: float = DLS_EPSILON
) -> np.ndarray:
    """Weighted damped least-squares right inverse ``W J^T (J W J^T + eps I)^-1``.

    With ``W = diag(weights)``, ``q' = W J^T (J W J^T + eps I)^-1 x'`` minimises
    ``|J q' - x'|^2 + eps q'^T W^-1 q'``; for small eps it is the
    ``W^-1``-weighted minimum-norm solution of ``J q' = x'``.  A joint with a
    small weight moves little where other joints can do the task, and still
    moves where only it can.

    Parameters
    ----------
    J : array of shape (m, n)
    weights : array of shape (n,)
        In (0, 1]; all ones gives :func:`dls_pseudo_inverse`.
    epsilon : float
        DLS damping, > 0.

    Returns
    -------
    array of shape (n, m)
    """
    (J,) = _jacobians([J])
    JW = J * _weights(weights, J.shape[1])
    return JW.T @ np.linalg.inv(JW @ J.T + _epsilon(epsilon) * np.eye(J.shape[0]))


def joint_limit_weights(
    q: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    buffer: float,
    floor: float,
) -> np.ndarray:
    """Joint weights that fall smoothly from 1 to ``floor`` over the last ``buffer`` rad to a limit.

    ``w_i = floor + (1 - floor) s(d_i / buffer)`` with ``d_i`` the distance of
    ``q_i`` to its nearer limit (0 at and beyond it) and ``s(t) = 3 t^2 - 2 t^3``
    on [0, 1] (1 above), so ``w`` is continuously differentiable in q.

    Parameters
    ----------
    q, lower, upper : arrays of shape (n,)
        Joint positions and limits, rad (+-inf: no limit).
    buffer : float
        Width of the zone before a limit, rad (> 0).
    floor : float
        Weight at the limit, in (0, 1].

    Returns
    -------
    array of shape (n,), in [floor, 1]
    """
    buffer = as_positive(buffer, "buffer")
    floor = as_number(floor, "floor", minimum=0.0, strict_minimum=True, maximum=1.0)
    q = as_array(q, "q", finite=False)
    t = np.clip(np.minimum(q - lower, upper - q) / buffer, 0.0, 1.0)
    return floor + (1.0 - floor) * t * t * (3.0 - 2.0 * t)


def _pinv_derivatives(J: list[np.ndarray], epsilon: float) -> list[np.ndarray]:
    """Unchecked core of :func:`dls_pseudo_inverse_derivatives` (the compiled kernel)."""
    m = J[0].shape[0]
    return list(dls_inverse_derivatives(np.array(J), 0, m, len(J), epsilon, _BINOM))


def _pinv_derivatives_numpy(J: list[np.ndarray], epsilon: float) -> list[np.ndarray]:
    """The numpy reference of the DLS inverse derivatives (the kernel's test reference)."""
    order = len(J)
    m = J[0].shape[0]
    # Z^(k) = sum_l C(k, l) J^(l) J^(k-l)^T; Z^(0) carries the damping.
    Z = []
    for k in range(order):
        Zk = sum(comb(k, l) * (J[l] @ J[k - l].T) for l in range(k + 1))
        Z.append(Zk)
    Z[0] = Z[0] + epsilon * np.eye(m)
    W0 = np.linalg.inv(Z[0])
    # W = Z^-1; from Z W = I: W^(k) = -W sum_{l=1..k} C(k, l) Z^(l) W^(k-l)  (5.4 and beyond).
    W = [W0]
    for k in range(1, order):
        acc = sum(comb(k, l) * (Z[l] @ W[k - l]) for l in range(1, k + 1))
        W.append(-W0 @ acc)
    # J#^(k) = sum_l C(k, l) J^(l)^T W^(k-l)  (5.5).
    return [sum(comb(k, l) * (J[l].T @ W[k - l]) for l in range(k + 1)) for k in range(order)]


def dls_pseudo_inverse_derivatives(
    J_derivatives: Sequence[np.ndarray], epsilon: float = DLS_EPSILON
) -> list[np.ndarray]:
    """The DLS pseudo-inverse and its time derivatives, (5.4)-(5.5) and one order beyond.

    With ``Z = J J^T + eps I`` and ``W = Z^-1``, ``W' = -W Z' W`` (5.4a),
    ``W''`` as (5.4b) and in general ``W^(k) = -W sum_{l>=1} C(k, l) Z^(l) W^(k-l)``
    (from ``Z W = I``); then ``J#^(k) = sum_l C(k, l) J^(l)^T W^(k-l)`` (5.5a-b,
    and the third derivative for the snap level, our extension).

    Parameters
    ----------
    J_derivatives : sequence of 1 to 4 arrays of shape (m, n)
        ``[J, J', J'', J''']`` (a prefix of it).
    epsilon : float
        DLS damping, > 0.

    Returns
    -------
    list of arrays of shape (n, m)
        ``[J#, J#', ...]``, as many as Jacobian derivatives were given.
    """
    J = _jacobians(J_derivatives)
    return _pinv_derivatives(J, _epsilon(epsilon))


def _projector_derivatives(J: list[np.ndarray], P: list[np.ndarray]) -> list[np.ndarray]:
    n = J[0].shape[1]
    N = [np.eye(n) - P[0] @ J[0]]
    for k in range(1, len(J)):
        N.append(-sum(comb(k, l) * (P[l] @ J[k - l]) for l in range(k + 1)))
    return N


def null_space_projector_derivatives(
    J_derivatives: Sequence[np.ndarray], epsilon: float = DLS_EPSILON
) -> list[np.ndarray]:
    """The static null-space projector ``N = I - J# J`` and its time derivatives (5.3).

    ``N^(k) = -sum_l C(k, l) J#^(l) J^(k-l)`` for ``k >= 1``; with the DLS
    inverse, ``N`` is only approximately a projector (thesis 5.2.1, footnote).

    Parameters
    ----------
    J_derivatives : sequence of 1 to 4 arrays of shape (m, n)
        ``[J, J', J'', J''']`` (a prefix of it).
    epsilon : float
        DLS damping, > 0.

    Returns
    -------
    list of arrays of shape (n, n)
        ``[N, N', ...]``.
    """
    J = _jacobians(J_derivatives)
    P = _pinv_derivatives(J, _epsilon(epsilon))
    return _projector_derivatives(J, P)


def _map(
    J: list[np.ndarray],
    x: list[np.ndarray],
    null: list[np.ndarray] | None,
    epsilon: float,
    form: str,
    weights: np.ndarray | None = None,
) -> list[np.ndarray]:
    """Unchecked core of :func:`map_cartesian_references` (the compiled kernel)."""
    order = len(x)
    out = map_task_references(
        np.array(J[:order]),
        slice(0, J[0].shape[0]),
        np.array(x),
        np.array(null) if null is not None else None,
        epsilon,
        form,
        weights,
    )
    return list(out)


def map_task_references(
    J: np.ndarray | Sequence[np.ndarray],
    rows: slice,
    cartesian: np.ndarray,
    null: np.ndarray | None,
    epsilon: float,
    form: str,
    weights: np.ndarray | None = None,
    compiled: bool = True,
) -> np.ndarray:
    """:func:`map_cartesian_references` on the task rows of a stack of J^(k), without checks.

    The hot path of the JacobianReferenceMapper: the inputs are trusted to
    be float arrays of the right shapes, finite, ``epsilon > 0``, ``form``
    in FORMS and ``weights`` in (0, 1].

    Parameters
    ----------
    J : array of shape (>= K, R, n), or a sequence of >= K arrays of shape (R, n)
        ``[J, J', ...]`` with all R rows of the spatial Jacobian.
    rows : slice
        The task's rows of J (m of them, step 1).
    cartesian : array of shape (K, m)
        ``x', x'', ...``.
    null : array of shape (K, n) or None
        ``q'_null, q''_null, ...``; None: no null-space motion.
    epsilon : float
        DLS damping.
    form : {"thesis", "derivative"}
        Task-space mapping.
    weights : array of shape (n,), optional
        Joint weights of the null-space projector.
    compiled : bool
        Use the compiled kernel (the default), else the numpy reference
        (for benchmarks and tests).

    Returns
    -------
    array of shape (K, n)
        ``q'_ref, q''_ref, ...``.
    """
    if compiled:
        order, n = cartesian.shape[0], J[0].shape[1]
        has_null = null is not None
        return map_references(
            J if isinstance(J, np.ndarray) else np.array(J),
            rows.start,
            cartesian,
            null if has_null else np.zeros((order, n)),
            has_null,
            epsilon,
            form == "derivative",
            _BINOM,
            np.ones(n) if weights is None else weights,
            weights is not None,
        )
    return np.array(
        _map_numpy(
            [Jk[rows] for Jk in J],
            list(cartesian),
            None if null is None else list(null),
            epsilon,
            form,
            weights,
        )
    )


def _map_numpy(
    J: list[np.ndarray],
    x: list[np.ndarray],
    null: list[np.ndarray] | None,
    epsilon: float,
    form: str,
    weights: np.ndarray | None = None,
) -> list[np.ndarray]:
    """The numpy reference of the mapping (the kernel's test reference)."""
    order = len(x)
    J = J[:order]
    P = _pinv_derivatives_numpy(J, epsilon)
    q_d: list[np.ndarray] = []
    for k in range(order):
        if form == "thesis":
            # (5.1): x^(k+1) = sum_m C(k, m) J^(m) q^(k+1-m), solved for q^(k+1) by J#.
            rhs = x[k] - sum(
                (comb(k, m) * (J[m] @ q_d[k - m]) for m in range(1, k + 1)), np.zeros_like(x[k])
            )
            q_d.append(P[0] @ rhs)
        else:
            q_d.append(sum(comb(k, m) * (P[m] @ x[k - m]) for m in range(k + 1)))
    if null is None:
        return q_d
    if weights is not None:  # S (J S)#^(k), S = W^1/2 held constant
        root = np.sqrt(weights)
        P = [root[:, None] * Pk for Pk in _pinv_derivatives_numpy([Jk * root for Jk in J], epsilon)]
    N = _projector_derivatives(J, P)
    # (5.3): d^k/dt^k (N q'_null) = sum_m C(k, m) N^(m) q_null^(k+1-m).
    return [
        q_d[k] + sum(comb(k, m) * (N[m] @ null[k - m]) for m in range(k + 1)) for k in range(order)
    ]


def map_cartesian_references(
    J_derivatives: Sequence[np.ndarray],
    cartesian: Sequence[np.ndarray],
    null: Sequence[np.ndarray] | None = None,
    epsilon: float = DLS_EPSILON,
    form: str = "thesis",
    weights: np.ndarray | None = None,
) -> list[np.ndarray]:
    """Joint velocity, acceleration, jerk and snap references from Cartesian ones, (5.1) and (5.3).

    Task part, ``form="thesis"`` (5.1a-c, snap ours)::

        q'_d    = J# x'
        q''_d   = J# (x''  - J' q'_d)
        q'''_d  = J# (x''' - 2 J' q''_d - J'' q'_d)
        q''''_d = J# (x'''' - 3 J' q'''_d - 3 J'' q''_d - J''' q'_d)

    ``form="derivative"``: ``q^(k+1)_d = d^k/dt^k (J# x') = sum_m C(k, m) J#^(m) x^(k+1-m)``.
    Null-space part (5.3a-c, snap ours): ``d^k/dt^k ((I - J# J) q'_null)``,
    added to the task part.

    Parameters
    ----------
    J_derivatives : sequence of arrays of shape (m, n)
        ``[J, J', J'', J''']``, at least as many as ``cartesian`` has entries
        (order k of the output needs ``J^(k-1)``).
    cartesian : sequence of 1 to 4 arrays of shape (m,)
        ``[x', x'', x''', x'''']`` (a prefix of it).
    null : sequence of arrays of shape (n,), optional
        ``[q'_null, q''_null, ...]``, as many as ``cartesian``; None: no
        null-space motion.
    epsilon : float
        DLS damping, > 0.
    form : {"thesis", "derivative"}
        Task-space mapping; see the module docstring.
    weights : array of shape (n,), optional
        Joint weights in (0, 1] (e.g. :func:`joint_limit_weights`) for the
        null-space part: ``N = I - J#_W J`` with ``J#_W`` the
        :func:`weighted_dls_inverse`, still (approximately) a projector onto
        the null space of J, but along directions that leave low-weight
        joints their null-space motion unmixed; its time derivatives hold
        the weights constant (exact wherever all weights are 1).  The task
        part is unchanged.

    Returns
    -------
    list of arrays of shape (n,)
        ``[q'_ref, q''_ref, q'''_ref, q''''_ref]``, as many as ``cartesian``.
    """
    as_choice(form, FORMS, "form")
    J = _jacobians(J_derivatives)
    m, n = J[0].shape
    if len(cartesian) < 1 or len(cartesian) > MAX_ORDER:
        raise ValueError(f"expected 1 to {MAX_ORDER} Cartesian references, got {len(cartesian)}")
    if len(J) < len(cartesian):
        raise ValueError(
            f"{len(cartesian)} Cartesian orders need as many Jacobian derivatives, got {len(J)}"
        )
    x = _vectors("cartesian", cartesian, m)
    if null is not None:
        if len(null) != len(cartesian):
            raise ValueError(f"null has {len(null)} orders, cartesian has {len(cartesian)}")
        null = _vectors("null", null, n)
    if weights is not None:
        weights = _weights(weights, n)
    return _map(J, x, null, _epsilon(epsilon), form, weights)


def _gain(name: str, gain: np.ndarray, n: int) -> np.ndarray:
    """A gain matrix (n, n), or its diagonal (n,)."""
    gain = as_array(gain, name)
    if gain.shape == (n,):
        gain = np.diag(gain)
    if gain.shape != (n, n):
        raise ValueError(
            f"{name} must have shape ({n},) (a diagonal) or ({n}, {n}), got {gain.shape}"
        )
    return gain


def null_space_pd(
    q: np.ndarray,
    q_dot: np.ndarray,
    q_ddot: np.ndarray,
    q_dddot: np.ndarray,
    K_null: np.ndarray,
    D_null: np.ndarray,
    q_nominal: np.ndarray,
    q_ddddot: np.ndarray | None = None,
) -> list[np.ndarray]:
    """Null-space PD towards a nominal configuration and its time derivatives, (5.6a-c).

    ::

        q'_null    = K (q_nominal - q) - D q'      (5.6a)
        q''_null   = -K q'   - D q''               (5.6b)
        q'''_null  = -K q''  - D q'''              (5.6c)
        q''''_null = -K q''' - D q''''             (ours)

    Parameters
    ----------
    q, q_dot, q_ddot, q_dddot : arrays of shape (n,)
        Link positions and their measured (or estimated) derivatives.
    K_null, D_null : arrays of shape (n,) or (n, n)
        Stiffness (1/s) and damping (dimensionless); a 1-D array is a diagonal.
        The thesis uses diag(5, 5, 5, 5, 2) and diag(1, 1, 1, 1, 0.1) (5.7-5.8).
    q_nominal : array of shape (n,)
        Resting configuration, rad (5.9).
    q_ddddot : array of shape (n,), optional
        Link snap; None means zero, because no link snap is measured or
        estimated in the control loop.

    Returns
    -------
    list of 4 arrays of shape (n,)
        ``[q'_null, q''_null, q'''_null, q''''_null]``.
    """
    q = as_vector(q, None, "q")
    n = q.size
    if n < 1:
        raise ValueError("q must be a non-empty 1-D array, got shape (0,)")
    q_dot = as_vector(q_dot, n, "q_dot")
    q_ddot = as_vector(q_ddot, n, "q_ddot")
    q_dddot = as_vector(q_dddot, n, "q_dddot")
    q_nominal = as_vector(q_nominal, n, "q_nominal")
    q_ddddot = np.zeros(n) if q_ddddot is None else as_vector(q_ddddot, n, "q_ddddot")
    K = _gain("K_null", K_null, n)
    D = _gain("D_null", D_null, n)
    return [
        K @ (q_nominal - q) - D @ q_dot,
        -K @ q_dot - D @ q_ddot,
        -K @ q_ddot - D @ q_dddot,
        -K @ q_dddot - D @ q_ddddot,
    ]
