"""Fitting QuatDS (thesis 4.5): from orientation demonstrations to the arrays of the model.

:func:`fit_quatds` does what :meth:`seds_drake.ds.quatds.QuatDS.fit` promises:

1. Remove sign flips in every trajectory (:func:`~seds_drake.core.quaternion.make_continuous`);
   reject jumps of more than ``max_step_deg`` between samples.
2. Attractor = Frechet mean of the final orientations; each trajectory is
   shifted by the world-frame rotation ``q_att o q_end*`` (left
   multiplication), so that it ends exactly at ``q_att``.
3. Samples are moved into the hemisphere of ``q_att`` (double cover) and
   mapped to ``T_{q_att}``; EM there (scikit-learn), hard assignment by
   maximum posterior, then per component the Frechet mean (4.39) and the
   covariance (4.40) of the logs at that mean; priors are the shares of the
   hard assignment.
4. Labels by Algorithm 2: ``Gamma_{q_i -> q_att}( log_{q_i}(q_{i+1}) ) / dt_i``
   (zero at the last sample).
5. ``A_k`` by least squares under the stability constraint, a convex SDP
   solved with pydrake's ``MathematicalProgram`` (Clarabel).

The stability constraint as an LMI
----------------------------------
With the Lyapunov matrix of (4.43) fixed to ``P = I`` (why, see
:mod:`seds_drake.ds.quatds`), (4.43) is imposed on the one-step transition
matrices ``M_k = I + dt A_k`` with a margin::

    M_k M_k^T  <=  rho^2 I,   rho = 1 - min_rate * dt  < 1       for every k.

For fixed ``P`` this is an LMI in ``A_k``; it is written as the Schur
complement ``[[-(A_k + A_k^T) - c I, A_k^T], [A_k, I/dt]] >= 0`` with
``c = (1 - rho^2)/dt``, which is well scaled (entries of order 1/dt, not
``1 - 1e-4``).  Because ``M -> [[rho^2 I, M], [M^T, I]]`` is affine, one LMI
per component implies it for every convex combination, i.e. for
``M(q) = sum_k gamma_k(q) M_k`` (which contains the double sum of (4.43)).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from seds_drake.core import quaternion as Q
from seds_drake.core.validation import as_int, as_number, as_positive
from seds_drake.training.mixture import contraction, mixture_posteriors


@dataclass(frozen=True)
class QuatDSFit:
    """The arrays of a fitted QuatDS (the ``_`` attributes of :class:`~seds_drake.ds.QuatDS`).

    Attributes
    ----------
    attractor : array of shape (4,)
    priors : array of shape (K,)
    means : array of shape (K, 4)
    covariances : array of shape (K, 3, 3)
    A : array of shape (K, 3, 3)
    dt : float
    trajectories : list of arrays of shape (T_i, 4)
        After the sign repair and the shift to the attractor.

    K can be smaller than the ``n_components`` asked for: a component that
    the hard assignment leaves (nearly) empty is dropped.
    """

    attractor: np.ndarray
    priors: np.ndarray
    means: np.ndarray
    covariances: np.ndarray
    A: np.ndarray
    dt: float
    trajectories: list


#: The hyperparameters of QuatDS (and of :func:`fit_quatds`) and their defaults.
HYPERPARAMETERS = {
    "n_components": 4,
    "random_state": 0,
    "dt": None,
    "min_rate": 0.5,
    "reg_covar": 1e-6,
    "max_step_deg": 30.0,
    "ridge": 1e-6,
}

_RULES = {
    "n_components": lambda v: as_int(v, "n_components", minimum=1),
    "random_state": lambda v: as_int(v, "random_state"),
    "dt": lambda v: None if v is None else as_positive(v, "dt"),
    "min_rate": lambda v: as_positive(v, "min_rate"),
    "reg_covar": lambda v: as_number(v, "reg_covar", minimum=0.0),
    "max_step_deg": lambda v: as_number(
        v, "max_step_deg", minimum=0.0, strict_minimum=True, maximum=180.0
    ),
    "ridge": lambda v: as_number(v, "ridge", minimum=0.0),
}


def validate_hyperparameters(**params) -> dict:
    """The QuatDS hyperparameters given (names of :data:`HYPERPARAMETERS`), checked and converted.

    The one check of them, used by :func:`fit_quatds` and by
    :meth:`~seds_drake.ds.quatds.QuatDS.load`: ``n_components`` and
    ``random_state`` are integers (>= 1 for the first), ``dt`` None or > 0,
    ``min_rate`` > 0, ``reg_covar`` and ``ridge`` >= 0, ``max_step_deg`` in
    (0, 180].  Raises ``ValueError`` naming the first invalid one (or an
    unknown name).
    """
    unknown = set(params) - set(HYPERPARAMETERS)
    if unknown:
        raise ValueError(f"unknown QuatDS hyperparameters {sorted(unknown)}")
    return {name: _RULES[name](value) for name, value in params.items()}


def _as_trajectory(item, index: int) -> tuple[np.ndarray, np.ndarray, str]:
    """(t, q, name) from a Demonstration with ``q`` set or a ``(t, q)`` pair."""
    from seds_drake.data.demonstration import Demonstration

    if isinstance(item, Demonstration):
        if item.q is None:
            raise ValueError(
                f"demonstration {index} ({item.name or 'unnamed'}) has no orientations (q)"
            )
        t, q, name = item.t, item.q, item.name or f"demonstration {index}"
    elif isinstance(item, tuple | list) and len(item) == 2:
        t = np.asarray(item[0], dtype=float)
        q = item[1]
        name = f"demonstration {index}"
    else:
        raise ValueError(
            f"demonstration {index} must be a Demonstration with q set or a (t, q) pair, "
            f"got {type(item).__name__}"
        )
    if t.ndim != 1 or not np.all(np.isfinite(t)):
        raise ValueError(f"{name}: t must be a finite 1-D array, got shape {t.shape}")
    q = Q.validate_unit(q, f"{name}: q")
    if q.ndim != 2 or len(q) != len(t):
        raise ValueError(f"{name}: q must have shape ({len(t)}, 4), got {q.shape}")
    if len(t) < 2:
        raise ValueError(f"{name}: at least 2 samples are needed, got {len(t)}")
    if np.any(np.diff(t) <= 0):
        raise ValueError(f"{name}: time stamps must be strictly increasing")
    return t, q, name


def _trajectories(demonstrations: Sequence, k: int) -> list[tuple[np.ndarray, np.ndarray, str]]:
    """Validated ``(t, q, name)`` of every demonstration, enough samples for K components."""
    if (
        isinstance(demonstrations, tuple)
        and len(demonstrations) == 2
        and np.ndim(demonstrations[0]) == 1
    ):
        raise ValueError("pass a list of (t, q) pairs, not a single pair")
    demos = [_as_trajectory(d, i) for i, d in enumerate(demonstrations)]
    if not demos:
        raise ValueError("no demonstrations given")
    n_total = sum(len(t) for t, _, _ in demos)
    if n_total < 2 * k:
        raise ValueError(
            f"{n_total} samples for {k} components: at least 2 per component are needed"
        )
    return demos


def _continuous(demos, max_step_deg: float) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Step 1: sign-repaired trajectories and their sample periods; large jumps raise."""
    trajs, periods = [], []
    for t, q, name in demos:
        q = Q.make_continuous(q)
        steps = np.degrees(Q.rotation_angle(q[:-1], q[1:]))
        if np.any(steps > max_step_deg):
            i = int(np.argmax(steps))
            raise ValueError(
                f"{name}: the orientation jumps by {steps[i]:.1f} degrees between samples "
                f"{i} and {i + 1} (max_step_deg={max_step_deg})"
            )
        trajs.append(q)
        periods.append(np.diff(t))
    return trajs, periods


def _shift_to_attractor(trajs: list[np.ndarray]) -> tuple[np.ndarray, list[np.ndarray]]:
    """Step 2: the attractor and every trajectory rotated (on the left) to end at it."""
    att = Q.frechet_mean(np.array([q[-1] for q in trajs]))
    shifted = []
    for q in trajs:
        q = q if np.dot(q[-1], att) >= 0 else -q
        shifted.append(Q.multiply(Q.multiply(att, Q.conjugate(q[-1])), q))
    return att, shifted


def _labels(shifted, periods, att) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Step 4 (Algorithm 2) on hemisphere-aligned samples: x = log_att(q), labels y, samples."""
    xs, ys, qcs = [], [], []
    for q, dti in zip(shifted, periods, strict=True):
        qc = Q.align_hemisphere(q, att)
        nxt = Q.align_hemisphere(np.vstack([q[1:], q[-1:]]), qc)
        step = Q.log_map(qc, nxt)
        at_att = Q.parallel_transport(qc, np.broadcast_to(att, qc.shape), step)
        y = Q.tangent_to_body(att, at_att) / np.append(dti, 1.0)[:, None]
        y[-1] = 0.0
        xs.append(Q.tangent_to_body(att, Q.log_map(att, qc)))
        ys.append(y)
        qcs.append(qc)
    return np.vstack(xs), np.vstack(ys), np.vstack(qcs)


def _tangent_mixture(x, qc, att, k: int, random_state: int, reg_covar: float):
    """Step 3: EM in T_att, then per component the Frechet mean (4.39) and covariance (4.40)."""
    from sklearn.mixture import GaussianMixture

    gmm = GaussianMixture(
        n_components=k,
        covariance_type="full",
        random_state=random_state,
        reg_covar=max(reg_covar, 1e-9),
    )
    labels = gmm.fit(x).predict(x)
    means, covs, priors = [], [], []
    for j in range(k):
        members = qc[labels == j]
        if len(members) < 2:
            continue  # a hard assignment can leave a component (nearly) empty: drop it
        mu = Q.frechet_mean(members, double_cover=False, initial=members[0])
        mu = mu if np.dot(mu, att) >= 0 else -mu
        u = Q.tangent_to_body(mu, Q.log_map(mu, Q.align_hemisphere(members, mu)))
        covs.append(u.T @ u / (len(members) - 1) + reg_covar * np.eye(3))
        means.append(mu)
        priors.append(len(members) / len(qc))
    return np.array(priors), np.array(means), np.array(covs)


def fit_contracting_matrices(
    x: np.ndarray, y: np.ndarray, gamma: np.ndarray, dt: float, min_rate: float, ridge: float
) -> np.ndarray:
    """Step 5: least squares ``sum_i |sum_k gamma_ik A_k x_i - y_i|^2`` s.t. the module's LMIs.

    Parameters
    ----------
    x : array of shape (n, 3)
        ``log_att(q_i)`` in the body basis at the attractor.
    y : array of shape (n, 3)
        Algorithm 2 labels.
    gamma : array of shape (n, K)
        Posteriors (4.42) of the samples.
    dt : float
        Period of Algorithm 1.
    min_rate : float
        Contraction rate; ``rho = 1 - min_rate * dt``.
    ridge : float
        Relative weight of ``||A_k||_F^2`` (see :class:`~seds_drake.ds.quatds.QuatDS`).

    Returns
    -------
    A : array of shape (K, 3, 3), with ``max_k ||I + dt A_k||_2 < 1``.

    Raises
    ------
    RuntimeError
        If the SDP fails or its solution does not contract.
    """
    from pydrake.solvers import ClarabelSolver, MathematicalProgram

    n, k = gamma.shape
    # f_i = sum_k gamma_ik A_k x_i is linear in vec(A_k) (row-major): rows of Phi per output.
    phi = np.einsum("nk,nj->nkj", gamma, x)  # (n, k, 3)
    big = np.zeros((n, 3, k, 3, 3))
    for r in range(3):
        big[:, r, :, r, :] = phi
    big = big.reshape(3 * n, 9 * k) / np.sqrt(n)
    rhs = y.reshape(3 * n) / np.sqrt(n)
    h = big.T @ big
    g = big.T @ rhs

    prog = MathematicalProgram()
    a_vars = [prog.NewContinuousVariables(3, 3, f"A{j}") for j in range(k)]
    flat = np.concatenate([a.reshape(-1) for a in a_vars])
    # A tiny ridge, relative to each component's own data scale, makes the solution
    # unique where the data leave a direction of A_k free.
    scale = np.repeat(np.diag(h).reshape(k, 9).mean(axis=1), 9)
    h = h + ridge * np.diag(np.maximum(scale, 1e-12))
    prog.AddQuadraticCost(2.0 * h, -2.0 * g, float(rhs @ rhs), flat, is_convex=True)
    rho = 1.0 - min_rate * dt
    c = (1.0 - rho**2) / dt
    # [[-(A + A^T) - c I, A^T], [A, I/dt]] >= 0 as F0 + sum_rs A_rs F_rs, one LMI per component.
    f0 = np.zeros((6, 6))
    f0[:3, :3] = -c * np.eye(3)
    f0[3:, 3:] = np.eye(3) / dt
    fs = []
    for r in range(3):
        for col in range(3):
            fi = np.zeros((6, 6))
            fi[r, col] -= 1.0
            fi[col, r] -= 1.0
            fi[col, 3 + r] = fi[3 + r, col] = 1.0
            fs.append(fi)
    for a in a_vars:
        prog.AddLinearMatrixInequalityConstraint([f0] + fs, a.reshape(-1))
    result = ClarabelSolver().Solve(prog)
    if not result.is_success():
        raise RuntimeError(
            f"the stability-constrained fit failed: {result.get_solution_result()}"
        )
    mats = np.array([result.GetSolution(a) for a in a_vars])
    worst = contraction(mats, dt)
    if worst >= 1.0:
        raise RuntimeError(f"fitted matrices are not contracting (max ||I + dt A|| = {worst})")
    return mats


def fit_quatds(
    demonstrations: Sequence,
    *,
    n_components: int = 4,
    random_state: int = 0,
    dt: float | None = None,
    min_rate: float = 0.5,
    reg_covar: float = 1e-6,
    max_step_deg: float = 30.0,
    ridge: float = 1e-6,
) -> QuatDSFit:
    """Fit QuatDS to orientation demonstrations, steps 1-5 of the module documentation.

    Parameters
    ----------
    demonstrations : sequence
        ``seds_drake.data.Demonstration`` records with ``q`` set, or
        ``(t, q)`` pairs with ``t`` of shape (T,) and ``q`` of shape (T, 4)
        (unit quaternions, scalar first).
    n_components, random_state, dt, min_rate, reg_covar, max_step_deg, ridge
        The hyperparameters of :class:`~seds_drake.ds.quatds.QuatDS`, same meaning.

    Returns
    -------
    QuatDSFit

    Raises
    ------
    ValueError
        For invalid hyperparameters or demonstrations (zero, non-unit or NaN
        quaternions, rotations of more than ``max_step_deg`` between samples,
        too few samples, ``min_rate * dt >= 1``).
    RuntimeError
        If the stability-constrained fit fails.
    """
    validate_hyperparameters(
        n_components=n_components, random_state=random_state, dt=dt, min_rate=min_rate,
        reg_covar=reg_covar, max_step_deg=max_step_deg, ridge=ridge,
    )
    k = int(n_components)
    demos = _trajectories(demonstrations, k)
    trajs, periods = _continuous(demos, max_step_deg)
    dt = float(np.median(np.concatenate(periods))) if dt is None else float(dt)
    if min_rate * dt >= 1.0:
        raise ValueError(f"min_rate * dt must be < 1, got {min_rate} * {dt}")
    att, shifted = _shift_to_attractor(trajs)
    x, y, qc = _labels(shifted, periods, att)
    priors, means, covs = _tangent_mixture(x, qc, att, k, random_state, reg_covar)
    gamma = mixture_posteriors(qc, priors, means, covs)
    A = fit_contracting_matrices(x, y, gamma, dt, min_rate, ridge)
    return QuatDSFit(attractor=att, priors=priors, means=means, covariances=covs, A=A, dt=dt,
                     trajectories=shifted)
