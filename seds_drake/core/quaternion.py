"""Unit quaternions as points of the Riemannian manifold S^3 (thesis 2.4-2.5).

Conventions
-----------
* Quaternions are **scalar first**, ``(w, x, y, z)``, like Drake's
  ``Quaternion`` (scipy's ``Rotation.as_quat`` is scalar *last*).
* Every function is batched over leading axes: a quaternion argument has
  shape ``(..., 4)`` and the leading shapes broadcast like numpy's.
* A rotation is represented twice, by ``q`` and ``-q`` (the double cover).
  Functions on the sphere S^3 (``log_map``, ``exp_map``,
  ``parallel_transport``, ``geodesic_distance``) are the plain sphere
  operations; functions about *rotations* (``rotation_angle``,
  ``to_rotation_vector``, ``frechet_mean`` by default) pick the
  representative that makes the answer a function of the rotation.
  :func:`make_continuous` removes sign flips along a trajectory and
  :func:`align_hemisphere` moves samples into the hemisphere of a reference.
* Tangent vectors at a base point ``p`` are 4-vectors orthogonal to ``p``
  (the embedding in R^4).  Where 3-vectors are handier they use the
  **body basis** of ``T_p S^3``: the 3-vector ``u`` stands for the tangent
  vector ``p o (0, u)`` (:func:`tangent_to_body` / :func:`body_to_tangent`).
  In that basis ``log_p(q)`` is half the body-frame rotation vector of
  ``p* o q``.
* Rotation vectors are ``angle * axis`` with the angle in ``[0, pi]``
  (full rotation angle, not the half angle of the sphere).
"""

from __future__ import annotations

import numpy as np

from seds_drake.core.validation import (
    UNIT_QUATERNION_TOLERANCE,
    as_array,
    as_int,
    as_unit_quaternions,
    as_vector,
)

UNIT_TOLERANCE = UNIT_QUATERNION_TOLERANCE
"""Largest accepted deviation of a quaternion's norm from 1 in :func:`validate_unit`
(:data:`seds_drake.core.validation.UNIT_QUATERNION_TOLERANCE`)."""

_SMALL = 1e-12
# Shapes of batched quaternions and 3-vectors.
_Q = (..., 4)
_V3 = (..., 3)


# --------------------------------------------------------------------------- validation


def validate_unit(
    q, name: str = "q", *, tol: float = UNIT_TOLERANCE, normalize: bool = True
) -> np.ndarray:
    """Check that ``q`` holds finite unit quaternions; return them (renormalised).

    Parameters
    ----------
    q : array_like of shape (..., 4)
    name : str
        Used in error messages.
    tol : float
        Largest accepted ``| |q| - 1 |``.  Use ``np.inf`` to accept any non-zero
        norm (the input is then normalised).
    normalize : bool
        Return ``q / |q|`` (True) or ``q`` unchanged.

    Raises
    ------
    ValueError
        Wrong last dimension, complex or NaN/inf entries, zero norm, or norm
        off by more than ``tol`` (the rule of
        :func:`seds_drake.core.validation.as_unit_quaternions`, for any leading shape).
    """
    arr = as_array(q, name, _Q)
    if arr.size == 0:
        return arr
    flat = as_unit_quaternions(arr.reshape(-1, 4), name, normalize=normalize, tol=tol)
    return flat.reshape(arr.shape)


def normalize(q) -> np.ndarray:
    """``q / |q|`` for non-zero finite quaternions of shape (..., 4); raises on zero or NaN."""
    return validate_unit(q, "q", tol=np.inf)


# --------------------------------------------------------------------------- algebra


def multiply(q1, q2) -> np.ndarray:
    """Hamilton product ``q1 o q2``, (2.20).

    Parameters
    ----------
    q1, q2 : array_like of shape (..., 4)
        Any quaternions (not necessarily unit); leading shapes broadcast.

    Returns
    -------
    array of shape (..., 4)
    """
    a = as_array(q1, "q1", _Q)
    b = as_array(q2, "q2", _Q)
    a1, b1, c1, d1 = np.moveaxis(a, -1, 0)
    a2, b2, c2, d2 = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            a1 * a2 - b1 * b2 - c1 * c2 - d1 * d2,
            a1 * b2 + b1 * a2 + c1 * d2 - d1 * c2,
            a1 * c2 - b1 * d2 + c1 * a2 + d1 * b2,
            a1 * d2 + b1 * c2 - c1 * b2 + d1 * a2,
        ],
        axis=-1,
    )


def conjugate(q) -> np.ndarray:
    """Conjugate ``q* = (w, -x, -y, -z)``, (2.21); the inverse of a unit quaternion."""
    arr = as_array(q, "q", _Q)
    return arr * np.array([1.0, -1.0, -1.0, -1.0])


def inverse(q) -> np.ndarray:
    """Inverse ``q* / |q|^2`` of non-zero quaternions of shape (..., 4), (2.21)."""
    arr = as_array(q, "q", _Q)
    n2 = np.sum(arr * arr, axis=-1, keepdims=True)
    if np.any(n2 < 1e-18):
        raise ValueError("cannot invert a zero quaternion")
    return conjugate(arr) / n2


def body_difference(q1, q2) -> np.ndarray:
    """``q1* o q2``: rotation taking ``q1`` onto ``q2``, in the body frame of ``q1`` (2.4)."""
    return multiply(conjugate(q1), q2)


def world_difference(q1, q2) -> np.ndarray:
    """``q2 o q1*``: the rotation taking ``q1`` onto ``q2`` expressed in the world frame (2.4)."""
    return multiply(q2, conjugate(q1))


# --------------------------------------------------------------------------- double cover


def align_hemisphere(q, reference) -> np.ndarray:
    """Flip ``q`` to ``-q`` wherever ``q . reference < 0`` (same rotations, nearest representative).

    Parameters
    ----------
    q : array_like of shape (..., 4)
    reference : array_like of shape (..., 4), broadcast against ``q``
    """
    a = as_array(q, "q", _Q)
    r = as_array(reference, "reference", _Q)
    sign = np.where(np.sum(a * r, axis=-1, keepdims=True) < 0.0, -1.0, 1.0)
    return a * sign


def make_continuous(q) -> np.ndarray:
    """Remove sign flips (``q_i -> -q_i`` jumps) along a trajectory.

    Each sample is replaced by the representative nearest to the previous
    (already repaired) one, so consecutive samples satisfy ``q_i . q_{i+1} >= 0``.
    The first sample keeps its sign.

    Parameters
    ----------
    q : array_like of shape (T, 4)

    Returns
    -------
    array of shape (T, 4)
    """
    arr = as_array(q, "q", _Q)
    if arr.ndim != 2:
        raise ValueError(f"q must have shape (T, 4), got {arr.shape}")
    dots = np.sum(arr[1:] * arr[:-1], axis=1)
    # A flip between i and i+1 changes the sign of every later sample.
    flips = np.concatenate([[1.0], np.cumprod(np.where(dots < 0.0, -1.0, 1.0))])
    return arr * flips[:, None]


# --------------------------------------------------------------------------- Riemannian geometry


def _dot(a, b) -> np.ndarray:
    return np.sum(a * b, axis=-1, keepdims=True)


def geodesic_distance(p, q, *, double_cover: bool = False) -> np.ndarray:
    """Great-circle distance ``arccos(p . q)`` on S^3, (4.39).

    Parameters
    ----------
    p, q : array_like of shape (..., 4)
        Unit quaternions.
    double_cover : bool
        Use ``arccos(|p . q|)``, the distance between the rotations (half the
        rotation angle between them), instead of the distance on the sphere.

    Returns
    -------
    array of shape (...,)
        In ``[0, pi]`` (``[0, pi/2]`` with ``double_cover``).
    """
    c = np.sum(as_array(p, "p", _Q) * as_array(q, "q", _Q), axis=-1)
    if double_cover:
        c = np.abs(c)
    return np.arccos(np.clip(c, -1.0, 1.0))


def rotation_angle(p, q) -> np.ndarray:
    """Angle in ``[0, pi]`` of the rotation between orientations ``p`` and ``q``, shape (...,)."""
    return 2.0 * geodesic_distance(p, q, double_cover=True)


def log_map(base, q) -> np.ndarray:
    """Logarithmic map ``log_base(q)`` of S^3 into the tangent space at ``base`` (2.5).

    ``log_p(q) = d(p, q) (q - (p.q) p) / |q - (p.q) p|``: the tangent vector at
    ``p`` pointing along the geodesic to ``q`` whose length is their distance.

    Parameters
    ----------
    base : array_like of shape (..., 4)
        Unit base points ``p``.
    q : array_like of shape (..., 4)
        Unit quaternions, not antipodal to ``base`` (there the map is undefined;
        align hemispheres first for rotations).

    Returns
    -------
    array of shape (..., 4)
        Tangent vectors, orthogonal to ``base``.
    """
    p = as_array(base, "base", _Q)
    x = as_array(q, "q", _Q)
    c = _dot(p, x)
    u = x - c * p
    nu = np.linalg.norm(u, axis=-1, keepdims=True)
    # arctan2(sin, cos) keeps full relative precision at small angles, where
    # arccos(cos) loses it (cos is 1 to round-off); |u| = sin(theta).
    theta = np.arctan2(nu, c)
    scale = np.where(nu > _SMALL, theta / np.maximum(nu, _SMALL), 1.0)
    return u * scale


def exp_map(base, v) -> np.ndarray:
    """Exponential map ``exp_base(v) = cos|v| base + sin|v| v/|v|`` of S^3 (2.5).

    Parameters
    ----------
    base : array_like of shape (..., 4)
        Unit base points.
    v : array_like of shape (..., 4)
        Tangent vectors at ``base`` (orthogonal to it).

    Returns
    -------
    array of shape (..., 4)
        Unit quaternions at geodesic distance ``|v|`` from ``base``.
    """
    p = as_array(base, "base", _Q)
    t = as_array(v, "v", _Q)
    n = np.linalg.norm(t, axis=-1, keepdims=True)
    sinc = np.where(n > 1e-8, np.sin(n) / np.maximum(n, _SMALL), 1.0 - n**2 / 6.0)
    out = np.cos(n) * p + sinc * t
    return out / np.linalg.norm(out, axis=-1, keepdims=True)


def parallel_transport(p, h, v) -> np.ndarray:
    """Parallel transport ``Gamma_{p->h}(v)`` along the geodesic from ``p`` to ``h`` (Fig. 2.8a).

    On the unit sphere ``Gamma_{p->h}(v) = v - (h.v) / (1 + p.h) (p + h)``: it
    keeps lengths and the angle to the geodesic, and maps ``T_p`` onto ``T_h``.

    Parameters
    ----------
    p, h : array_like of shape (..., 4)
        Unit quaternions, not antipodal.
    v : array_like of shape (..., 4)
        Tangent vectors at ``p``.

    Returns
    -------
    array of shape (..., 4)
        Tangent vectors at ``h``.
    """
    a = as_array(p, "p", _Q)
    b = as_array(h, "h", _Q)
    t = as_array(v, "v", _Q)
    denom = 1.0 + _dot(a, b)
    if np.any(denom < 1e-10):
        raise ValueError("parallel transport between antipodal points is undefined")
    return t - _dot(b, t) / denom * (a + b)


def tangent_to_body(base, v) -> np.ndarray:
    """Coordinates ``u`` (shape (..., 3)) of tangent vectors ``v = base o (0, u)`` at ``base``."""
    return multiply(conjugate(base), v)[..., 1:]


def body_to_tangent(base, u) -> np.ndarray:
    """Tangent 4-vectors ``base o (0, u)`` at ``base`` from body-basis coordinates ``u`` (...,3)."""
    uu = as_array(u, "u", _V3)
    pure = np.concatenate([np.zeros(uu.shape[:-1] + (1,)), uu], axis=-1)
    return multiply(base, pure)


def frechet_mean(
    q,
    weights=None,
    *,
    double_cover: bool = True,
    initial=None,
    tol: float = 1e-12,
    max_iter: int = 100,
) -> np.ndarray:
    """Iterative Frechet (Karcher) mean on S^3, (4.39).

    Repeats ``mu <- exp_mu( sum_i w_i log_mu(q_i) / sum_i w_i )`` until the step
    is below ``tol``: a Riemannian gradient descent on ``sum_i w_i d(q_i, mu)^2``.

    Parameters
    ----------
    q : array_like of shape (N, 4)
        Unit quaternions.
    weights : array_like of shape (N,), optional
        Non-negative weights, not all zero.
    double_cover : bool
        Treat ``q`` and ``-q`` as the same rotation (each sample is moved into
        the hemisphere of the current mean at every iteration).
    initial : array_like of shape (4,), optional
        Starting point; default the normalised chordal mean of the aligned samples.
    tol, max_iter : float, int
        Stopping rule.

    Returns
    -------
    array of shape (4,)
    """
    x = validate_unit(q, "q")
    if x.ndim != 2 or len(x) == 0:
        raise ValueError(f"q must have shape (N, 4) with N >= 1, got {x.shape}")
    if weights is None:
        w = np.ones(len(x))
    else:
        w = as_vector(weights, len(x), "weights")
        if np.any(w < 0) or w.sum() <= 0:
            raise ValueError("weights must be non-negative and not all zero")
    w = w / w.sum()
    if initial is None:
        ref = x[np.argmax(w)]
        aligned = align_hemisphere(x, ref) if double_cover else x
        mu = w @ aligned
        if np.linalg.norm(mu) < 1e-9:
            mu = ref
        mu = mu / np.linalg.norm(mu)
    else:
        mu = validate_unit(initial, "initial")
    for _ in range(max_iter):
        xs = align_hemisphere(x, mu) if double_cover else x
        step = w @ log_map(mu, xs)
        mu = exp_map(mu, step)
        if np.linalg.norm(step) < tol:
            break
    return mu


# --------------------------------------------------------------------------- rotation vectors


def to_rotation_vector(q) -> np.ndarray:
    """Rotation vector ``angle * axis`` (angle in [0, pi]) of unit quaternions (..., 4) -> (..., 3).

    This is ``quat2rotvec`` of Algorithm 1; ``q`` and ``-q`` give the same vector.
    """
    x = validate_unit(q, "q", tol=np.inf)
    x = np.where(x[..., :1] < 0.0, -x, x)
    v = x[..., 1:]
    s = np.linalg.norm(v, axis=-1, keepdims=True)
    half = np.arctan2(s, x[..., :1])
    scale = np.where(s > 1e-8, 2.0 * half / np.maximum(s, _SMALL), 2.0 / x[..., :1])
    return v * scale


def from_rotation_vector(r) -> np.ndarray:
    """Unit quaternions (..., 4), ``w >= 0`` for angles up to pi, from rotation vectors (..., 3)."""
    rv = as_array(r, "r", _V3)
    angle = np.linalg.norm(rv, axis=-1, keepdims=True)
    half = 0.5 * angle
    sinc = np.where(angle > 1e-8, np.sin(half) / np.maximum(angle, _SMALL), 0.5 - angle**2 / 48.0)
    return np.concatenate([np.cos(half), sinc * rv], axis=-1)


# --------------------------------------------------------------------------- matrices and Drake


def to_matrix(q) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of unit quaternions (..., 4): ``v_world = R v_body``."""
    x = validate_unit(q, "q")
    w, a, b, c = np.moveaxis(x, -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (b * b + c * c), 2 * (a * b - c * w), 2 * (a * c + b * w)], axis=-1),
            np.stack([2 * (a * b + c * w), 1 - 2 * (a * a + c * c), 2 * (b * c - a * w)], axis=-1),
            np.stack([2 * (a * c - b * w), 2 * (b * c + a * w), 1 - 2 * (a * a + b * b)], axis=-1),
        ],
        axis=-2,
    )


def rotate(q, v) -> np.ndarray:
    """Rotate 3-vectors ``v`` (..., 3) by unit quaternions ``q`` (..., 4): ``vec(q o v o q*)``."""
    vv = as_array(v, "v", _V3)
    pure = np.concatenate([np.zeros(vv.shape[:-1] + (1,)), vv], axis=-1)
    return multiply(multiply(q, pure), conjugate(q))[..., 1:]


def to_drake_quaternion(q):
    """A ``pydrake.common.eigen_geometry.Quaternion`` from one (normalised) quaternion (4,)."""
    from pydrake.common.eigen_geometry import Quaternion

    x = validate_unit(q, "q", tol=np.inf)
    if x.shape != (4,):
        raise ValueError(f"q must have shape (4,), got {x.shape}")
    return Quaternion(wxyz=x)


def from_drake_quaternion(quaternion) -> np.ndarray:
    """The (4,) array ``(w, x, y, z)`` of a Drake ``Quaternion``."""
    return np.asarray(quaternion.wxyz(), dtype=float).copy()


def to_rotation_matrix(q):
    """A ``pydrake.math.RotationMatrix`` from one unit quaternion of shape (4,)."""
    from pydrake.math import RotationMatrix

    return RotationMatrix(to_drake_quaternion(q))


def from_rotation_matrix(rotation) -> np.ndarray:
    """Unit quaternion (4,) with ``w >= 0`` of a Drake ``RotationMatrix`` or a (3, 3) array."""
    from pydrake.math import RotationMatrix

    if not isinstance(rotation, RotationMatrix):
        m = as_array(rotation, "rotation", (3, 3))
        if not np.allclose(m @ m.T, np.eye(3), atol=1e-6) or np.linalg.det(m) <= 0:
            raise ValueError("rotation matrix is not orthonormal with determinant +1")
        rotation = RotationMatrix(m)
    q = from_drake_quaternion(rotation.ToQuaternion())
    return q if q[0] >= 0 else -q


# --------------------------------------------------------------------------- sampling


def random_unit_quaternions(n: int, rng: np.random.Generator | int | None = None) -> np.ndarray:
    """``n`` unit quaternions uniformly distributed over S^3 (hence over SO(3)), shape (n, 4)."""
    n = as_int(n, "n", minimum=0)
    gen = np.random.default_rng(rng)
    x = gen.standard_normal((n, 4))
    return x / np.linalg.norm(x, axis=1, keepdims=True)


def geodesic_dtw(a, b, *, squared: bool = False) -> tuple[float, int]:
    """Dynamic time warping between two orientation trajectories with the rotation angle as cost.

    Parameters
    ----------
    a : array_like of shape (T1, 4)
    b : array_like of shape (T2, 4)
        Unit quaternions; ``q`` and ``-q`` are the same orientation.
    squared : bool
        False: minimise the sum of rotation angles along the warping path and
        return that sum.  True: the thesis's form (4.46), ``sqrt(min sum angle^2)``
        (as :func:`seds_drake.studies.metrics.dtw` does for positions).

    Returns
    -------
    cost : float
        Radians (sum of angles, or (4.46)).
    length : int
        Number of cells on the optimal path (``cost / length`` is the mean angle
        when ``squared`` is False).
    """
    qa = validate_unit(a, "a")
    qb = validate_unit(b, "b")
    if qa.ndim != 2 or qb.ndim != 2 or len(qa) == 0 or len(qb) == 0:
        raise ValueError("a and b must have shapes (T1, 4) and (T2, 4) with T1, T2 >= 1")
    c = 2.0 * np.arccos(np.clip(np.abs(qa @ qb.T), 0.0, 1.0))
    if squared:
        c = c * c
    n, m = c.shape
    inf = np.inf
    d = np.full((n + 1, m + 1), inf)
    steps = np.zeros((n + 1, m + 1), dtype=np.int64)
    d[0, 0] = 0.0
    # Cells on one anti-diagonal depend only on the two previous ones: vectorise along it.
    for s in range(2, n + m + 1):
        i = np.arange(max(1, s - m), min(n, s - 1) + 1)
        j = s - i
        cand = np.stack([d[i - 1, j - 1], d[i - 1, j], d[i, j - 1]])
        lens = np.stack([steps[i - 1, j - 1], steps[i - 1, j], steps[i, j - 1]])
        k = np.argmin(cand, axis=0)
        cols = np.arange(len(i))
        d[i, j] = c[i - 1, j - 1] + cand[k, cols]
        steps[i, j] = lens[k, cols] + 1
    cost = float(np.sqrt(d[n, m])) if squared else float(d[n, m])
    return cost, int(steps[n, m])
