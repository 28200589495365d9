"""Jerk studies (thesis 4.4, Fig. 4.3-4.5): where and why the reference's jerk is large.

Spike ratios: for every Gaussian mean, a grid of points filling a cube of edge ``edge``
(1 mm in the thesis, i.e. a 1 mm^3 volume) centred on the mean is
evaluated with the model's exact time derivatives (``SEDS.derivatives``,
(4.21)-(4.27)); the ratio max |jerk| / min |jerk| over the cube (and the
same for acceleration) measures how abruptly the reference changes for a
tiny change of state.  An ill-conditioned Sigma_xx gives large ratios; the
eigenvalue bounds (4.33)-(4.34) are meant to remove them.

Jerk maps: |v|, |a| and |j| of the scaled DS over a plane through the
demonstrations (:func:`jerk_map`), with the jerk split by its cause
(:func:`jerk_split`).  Written as in (4.25), the jerk is

    xi''' = sum_k (A_k xi + b_k) h_k'' + 2 h_k' A_k xi' + h_k A_k xi'',

and with ``xi'' = sum_k h_k' (A_k xi + b_k) + h_k A_k xi'`` (4.21) it splits
into the part that a linear system with the weights frozen at the point
would have, ``j_A = (s Abar)^2 xi'`` with ``Abar = sum_k h_k A_k``, and the
rest, ``j_h``, in which every term holds a time derivative of some ``h_k``:
the transitions between the Gaussians' linear systems.  ``j_h`` is the sum
of ``j_h1 = 2 s Abar_1 xi' + s^2 Abar (Abar_1 xi + bbar_1)`` (first
derivatives of the weights) and ``j_h2 = s (Abar_2 xi + bbar_2)`` (second),
with ``Abar_n = sum_k h_k^(n) A_k`` and ``bbar_n = sum_k h_k^(n) b_k``.  As
``sum_k h_k^(n) = 0``, ``Abar_n xi + bbar_n = sum_k h_k^(n) (f_k - f)``: the
transitions matter where the weights change fast between Gaussians whose
linear systems ``f_k = A_k xi + b_k`` disagree.

This module computes; :mod:`seds_drake.reporting.jerk_plots` draws the slices
and the maps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from seds_drake.core.validation import as_array, as_int, as_positive, as_samples, as_scale
from seds_drake.ds.speed_limit import speed_limited_derivatives


def cube_grid(center, edge: float, n_per_axis: int = 5) -> np.ndarray:
    """Points of a regular grid filling a cube of edge ``edge`` centred on ``center``.

    Parameters
    ----------
    center : array of shape (d,)
    edge : float > 0
        Edge length (data units); 1e-3 m gives the thesis's 1 mm^3.
    n_per_axis : int >= 2

    Returns
    -------
    array of shape (n_per_axis**d, d)
    """
    center = np.asarray(center, dtype=float)
    if center.ndim != 1 or not np.all(np.isfinite(center)):
        raise ValueError("center must be a finite 1-D array")
    if not edge > 0:
        raise ValueError(f"edge must be > 0, got {edge}")
    if int(n_per_axis) < 2:
        raise ValueError(f"n_per_axis must be >= 2, got {n_per_axis}")
    ticks = np.linspace(-0.5 * edge, 0.5 * edge, int(n_per_axis))
    mesh = np.meshgrid(*([ticks] * center.size), indexing="ij")
    return center + np.stack([m.ravel() for m in mesh], axis=1)


def spike_ratios(model, edge: float = 1e-3, n_per_axis: int = 5, scale: float = 1.0) -> dict:
    """Largest max/min ratios of |acceleration| and |jerk| over a cube around each mean.

    Parameters
    ----------
    model : seds_drake.ds.seds.SEDS (fitted)
    edge : float
        Cube edge in data units (thesis: 1 mm).
    n_per_axis : int
        Grid points per axis of the cube.
    scale : float
        Speed factor s of the DS (the n-th derivative scales as s^n; ratios do not).

    Returns
    -------
    dict with ``acc_ratio`` and ``jerk_ratio`` (largest over Gaussians),
    ``acc_ratio_per_gaussian`` and ``jerk_ratio_per_gaussian`` (K,) and
    ``worst_gaussian`` (index of the largest jerk ratio).
    """
    means = np.asarray(model.means_, dtype=float)
    d = model.n_features_in_
    acc_r, jerk_r = [], []
    tiny = np.finfo(float).tiny
    for mu in means[:, :d]:
        pts = cube_grid(mu, edge, n_per_axis)
        der = model.derivatives(pts, order=3, scale=scale)
        a = np.linalg.norm(der[1], axis=1)
        j = np.linalg.norm(der[2], axis=1)
        acc_r.append(float(a.max() / max(a.min(), tiny)))
        jerk_r.append(float(j.max() / max(j.min(), tiny)))
    acc_r, jerk_r = np.array(acc_r), np.array(jerk_r)
    return {
        "acc_ratio": float(acc_r.max()),
        "jerk_ratio": float(jerk_r.max()),
        "acc_ratio_per_gaussian": acc_r.tolist(),
        "jerk_ratio_per_gaussian": jerk_r.tolist(),
        "worst_gaussian": int(np.argmax(jerk_r)),
    }


def jerk_slice(model, center, half_width: float, n: int = 121, axes=(0, 1)) -> tuple:
    """|jerk| over a square slice of the workspace through ``center`` (Fig. 4.3b).

    Parameters
    ----------
    model : fitted SEDS
    center : array of shape (d,)
    half_width : float
        Half the side of the square (data units).
    n : int
        Grid points per side.
    axes : (int, int)
        The two coordinates spanned by the slice; the others stay at ``center``.

    Returns
    -------
    u, v : arrays of shape (n,), coordinates along the two axes
    jerk : array of shape (n, n), |jerk|, ``jerk[i, j]`` at (u[j], v[i])
    """
    center = np.asarray(center, dtype=float)
    u = center[axes[0]] + np.linspace(-half_width, half_width, n)
    v = center[axes[1]] + np.linspace(-half_width, half_width, n)
    U, V = np.meshgrid(u, v)
    pts = np.repeat(center[None, :], U.size, axis=0)
    pts[:, axes[0]] = U.ravel()
    pts[:, axes[1]] = V.ravel()
    der = model.derivatives(pts, order=3)
    return u, v, np.linalg.norm(der[2], axis=1).reshape(n, n)


# ----------------------------------------------------------------------------- jerk maps


class JerkSplit(NamedTuple):
    """The jerk of the scaled DS split by its cause (see the module docstring).

    Attributes
    ----------
    velocity, acceleration, jerk : arrays of shape (N, d)
        ``xi'``, ``xi''``, ``xi'''`` of ``xi' = s f(xi)``.
    mixture : array of shape (N, d)
        ``j_A = (s Abar)^2 xi'``, the jerk with the weights h_k frozen.
    transitions_first : array of shape (N, d)
        ``j_h1``, the terms with first time derivatives of the h_k.
    transitions_second : array of shape (N, d)
        ``j_h2``, the terms with second time derivatives of the h_k.
    """

    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray
    mixture: np.ndarray
    transitions_first: np.ndarray
    transitions_second: np.ndarray

    @property
    def transitions(self) -> np.ndarray:
        """``j_h = j_h1 + j_h2``: every term with a time derivative of some h_k."""
        return self.transitions_first + self.transitions_second


def jerk_split(model, x, scale: float = 1.0) -> JerkSplit:
    """Velocity, acceleration and jerk of ``xi' = s f(xi)``, the jerk split as in (4.21), (4.25).

    Computed from the model's parameters (``weights``, ``A_``, ``b_`` and
    the position covariances), not with ``SEDS.derivatives``, so that the
    sum of the parts equalling its jerk checks both.

    Parameters
    ----------
    model : fitted SEDS
    x : array of shape (N, d)
        Positions in model coordinates.
    scale : float > 0
        Speed factor s.

    Returns
    -------
    JerkSplit
    """
    d = model.n_features_in_
    x = as_samples(x, "x", d)
    s = as_scale(scale)
    h = model.weights(x)  # (N, K)
    mu = model.means_[:, :d]
    prec = np.linalg.inv(model.covariances_[:, :d, :d])
    A, b = model.A_, model.b_

    def mix(w):  # sum_k w_k A_k and sum_k w_k b_k per point
        return np.einsum("nk,kij->nij", w, A), w @ b

    def apply(M, y):
        return np.einsum("nij,nj->ni", M, y)

    A0, b0 = mix(h)
    v = s * (apply(A0, x) + b0)
    pe = np.einsum("kij,nkj->nki", prec, x[:, None, :] - mu)  # P_k (xi - mu_k)
    l1 = -np.einsum("nki,ni->nk", pe, v)  # d/dt log(pi_k N_k) along the flow
    u1 = l1 - np.einsum("nk,nk->n", h, l1)[:, None]  # d/dt log h_k
    h1 = h * u1
    A1, b1 = mix(h1)
    a_h = s * (apply(A1, x) + b1)
    a_A = s * apply(A0, v)
    a = a_h + a_A
    l2 = -np.einsum("nki,ni->nk", pe, a) - np.einsum("ni,kij,nj->nk", v, prec, v)
    u2 = l2 - np.einsum("nk,nk->n", h1, l1)[:, None] - np.einsum("nk,nk->n", h, l2)[:, None]
    h2 = h1 * u1 + h * u2
    A2, b2 = mix(h2)
    mixture = s * apply(A0, a_A)
    first = 2.0 * s * apply(A1, v) + s * apply(A0, a_h)
    second = s * (apply(A2, x) + b2)
    return JerkSplit(v, a, mixture + first + second, mixture, first, second)


def principal_plane(points) -> np.ndarray:
    """The two principal directions of ``points`` (largest spread first), as rows.

    Parameters
    ----------
    points : array of shape (N, d), N >= 2, d >= 2

    Returns
    -------
    array of shape (2, d), orthonormal rows; each row's largest entry is positive
    """
    points = as_samples(points, "points", min_samples=2)
    if points.shape[1] < 2:
        raise ValueError(f"points must have at least 2 columns, got {points.shape[1]}")
    _, _, vt = np.linalg.svd(points - points.mean(axis=0), full_matrices=False)
    basis = vt[:2].copy()
    # SVD signs are arbitrary; fix them so that the picture does not flip
    basis *= np.sign(basis[np.arange(2), np.abs(basis).argmax(axis=1)])[:, None]
    return basis


@dataclass(frozen=True)
class JerkMap:
    """Norms of the DS's derivatives over a plane ``origin + u e_0 + v e_1``.

    Every map is an array of shape (len(v), len(u)), ``map[i, j]`` at
    ``(u[j], v[i])``, in the data's units (m, m/s, m/s^2, m/s^3) and of the
    scaled DS.

    Attributes
    ----------
    u, v : arrays of shape (nu,), (nv,)
        Coordinates along the plane's two directions.
    origin : array of shape (d,)
    basis : array of shape (2, d)
        The directions e_0, e_1 (orthonormal rows).
    scale : float
        Speed factor s.
    max_speed : float or None
        The speed limit of the ``limited_*`` maps (None: they are None).
    speed, acceleration, jerk : arrays
        |v|, |a|, |j| of ``s f``.
    mixture, transitions : arrays
        |j_A| and |j_h| (:class:`JerkSplit`).
    transitions_first, transitions_second : arrays
        |j_h1| and |j_h2|.
    data_distance : array
        Distance of each point to the nearest demonstration sample.
    gaussian_distance : array
        Smallest Mahalanobis distance of each point to a Gaussian (position marginal).
    second_weight : array
        The second largest weight h_k at each point: near 0 inside one
        Gaussian's region, up to 1/2 on a transition between two.
    limited_speed, limited_acceleration, limited_jerk : arrays or None
        |v|, |a|, |j| of the speed-limited DS (:mod:`seds_drake.ds.speed_limit`).
    demos : list of arrays of shape (T, 2)
        The demonstrations projected on the plane.
    means : array of shape (K, 2)
        The Gaussians' position means projected on the plane.
    attractor : array of shape (2,)
        The attractor projected on the plane.
    """

    u: np.ndarray
    v: np.ndarray
    origin: np.ndarray
    basis: np.ndarray
    scale: float
    max_speed: float | None
    speed: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray
    mixture: np.ndarray
    transitions: np.ndarray
    transitions_first: np.ndarray
    transitions_second: np.ndarray
    data_distance: np.ndarray
    gaussian_distance: np.ndarray
    second_weight: np.ndarray
    limited_speed: np.ndarray | None
    limited_acceleration: np.ndarray | None
    limited_jerk: np.ndarray | None
    demos: list
    means: np.ndarray
    attractor: np.ndarray


def nearest_distance(points, data) -> np.ndarray:
    """Euclidean distance of each row of ``points`` (N, d) to the nearest row of ``data``."""
    from scipy.spatial import cKDTree

    return cKDTree(as_samples(data, "data")).query(as_samples(points, "points"))[0]


def gaussian_distance(model, points) -> np.ndarray:
    """Smallest Mahalanobis distance of each point (N, d) to a Gaussian's position marginal."""
    d = model.n_features_in_
    points = as_samples(points, "points", d)
    chol = np.linalg.cholesky(model.covariances_[:, :d, :d])
    diff = points[:, None, :] - model.means_[None, :, :d]  # (N, K, d)
    white = np.linalg.solve(chol[None], diff[..., None])[..., 0]
    return np.sqrt((white**2).sum(axis=-1)).min(axis=1)


def _second_weight(model, points: np.ndarray) -> np.ndarray:
    h = model.weights(points)
    if h.shape[1] < 2:
        return np.zeros(len(points))
    return np.partition(h, -2, axis=1)[:, -2]


def jerk_map(
    model,
    demos,
    scale: float = 1.0,
    max_speed: float | None = None,
    n: int = 121,
    margin: float = 0.05,
    origin=None,
) -> JerkMap:
    """|v|, |a|, |j| and the jerk's split over the plane of the demonstrations' starts.

    The plane is spanned by the two principal directions of the
    demonstrations' start points (:func:`principal_plane`), passes through
    ``origin`` (default: the attractor) and covers the demonstrations'
    projection grown by ``margin`` on every side.

    Parameters
    ----------
    model : fitted SEDS
    demos : list of arrays of shape (T_i, d), at least two
        Demonstrated positions in model coordinates.
    scale : float > 0
        Speed factor s of the DS.
    max_speed : float > 0 or None
        Also map the DS limited to this speed (m/s, :mod:`seds_drake.ds.speed_limit`).
    n : int >= 2
        Grid points along the longer side (the other in proportion).
    margin : float >= 0
        Border around the demonstrations (data units).
    origin : array of shape (d,), optional
        A point of the plane (default ``model.attractor_``).

    Returns
    -------
    JerkMap
    """
    d = model.n_features_in_
    demos = [as_samples(demo, f"demos[{i}]", d) for i, demo in enumerate(demos)]
    if len(demos) < 2:
        raise ValueError(f"demos must hold at least two demonstrations, got {len(demos)}")
    s = as_scale(scale)
    n = as_int(n, "n", minimum=2)
    margin = as_array(margin, "margin", ())
    if margin < 0.0:
        raise ValueError(f"margin must be >= 0, got {float(margin)}")
    v_max = None if max_speed is None else as_positive(max_speed, "max_speed")
    origin = np.array(model.attractor_ if origin is None else as_array(origin, "origin", (d,)))
    basis = principal_plane(np.array([demo[0] for demo in demos]))
    data = np.vstack(demos)
    projected = (data - origin) @ basis.T
    low = projected.min(axis=0) - margin
    high = projected.max(axis=0) + margin
    side = high - low
    counts = np.maximum(2, np.round(n * side / side.max()).astype(int))
    u = np.linspace(low[0], high[0], counts[0])
    v = np.linspace(low[1], high[1], counts[1])
    U, V = np.meshgrid(u, v)
    points = origin + U.reshape(-1, 1) * basis[0] + V.reshape(-1, 1) * basis[1]
    split = jerk_split(model, points, s)

    def norm_map(y):
        return np.linalg.norm(y, axis=-1).reshape(U.shape)

    limited = [None, None, None]
    if v_max is not None:
        lim = speed_limited_derivatives(model, points, 3, s, v_max)
        limited = [norm_map(lim[k]) for k in range(3)]
    return JerkMap(
        u=u,
        v=v,
        origin=origin,
        basis=basis,
        scale=s,
        max_speed=v_max,
        speed=norm_map(split.velocity),
        acceleration=norm_map(split.acceleration),
        jerk=norm_map(split.jerk),
        mixture=norm_map(split.mixture),
        transitions=norm_map(split.transitions),
        transitions_first=norm_map(split.transitions_first),
        transitions_second=norm_map(split.transitions_second),
        data_distance=nearest_distance(points, data).reshape(U.shape),
        gaussian_distance=gaussian_distance(model, points).reshape(U.shape),
        second_weight=_second_weight(model, points).reshape(U.shape),
        limited_speed=limited[0],
        limited_acceleration=limited[1],
        limited_jerk=limited[2],
        demos=[(demo - origin) @ basis.T for demo in demos],
        means=(model.means_[:, :d] - origin) @ basis.T,
        attractor=(model.attractor_ - origin) @ basis.T,
    )


#: Distance bands (m) to the nearest demonstration sample for :func:`jerk_map_summary`.
DISTANCE_BANDS_M = (0.0, 0.01, 0.02, 0.05, 0.1, math.inf)


def _stats(values: np.ndarray) -> dict:
    if values.size == 0:
        return {"median": None, "p99": None, "max": None}
    p50, p99 = np.percentile(values, [50, 99])
    return {"median": float(p50), "p99": float(p99), "max": float(values.max())}


def jerk_map_summary(jmap: JerkMap, threshold: float = 1000.0) -> dict:
    """The numbers of a :class:`JerkMap`: maxima, the split where |j| > ``threshold``, bands.

    Parameters
    ----------
    jmap : JerkMap
    threshold : float > 0
        A jerk (data units / s^3) above which a point counts as a spike.

    Returns
    -------
    dict (JSON types) with ``max`` (largest of every map), ``spikes`` (count
    and share of the points with |j| > threshold, the share |j_h| / |j| and
    |j_A| there, their distances to the data and to the Gaussians, and the
    second largest weight there and elsewhere) and ``by_data_distance`` (per band of distance to the
    nearest demonstration sample: point count and median / 99th percentile /
    max of |v|, |a|, |j|, |j_A|, |j_h| and the limited maps).
    """
    threshold = as_positive(threshold, "threshold")
    maps = {
        "speed": jmap.speed,
        "acceleration": jmap.acceleration,
        "jerk": jmap.jerk,
        "mixture": jmap.mixture,
        "transitions": jmap.transitions,
        "transitions_first": jmap.transitions_first,
        "transitions_second": jmap.transitions_second,
    }
    if jmap.max_speed is not None:
        maps.update(
            limited_speed=jmap.limited_speed,
            limited_acceleration=jmap.limited_acceleration,
            limited_jerk=jmap.limited_jerk,
        )
    spike = jmap.jerk > threshold
    share = jmap.transitions[spike] / jmap.jerk[spike]
    bands = []
    for low, high in zip(DISTANCE_BANDS_M[:-1], DISTANCE_BANDS_M[1:], strict=True):
        inside = (jmap.data_distance >= low) & (jmap.data_distance < high)
        band = {"distance_m": [low, None if math.isinf(high) else high]}
        band["points"] = int(inside.sum())
        band.update({name: _stats(value[inside]) for name, value in maps.items()})
        bands.append(band)
    return {
        "scale": jmap.scale,
        "max_speed": jmap.max_speed,
        "plane": {"origin": jmap.origin.tolist(), "basis": jmap.basis.tolist()},
        "points": int(jmap.jerk.size),
        "max": {name: float(value.max()) for name, value in maps.items()},
        "spikes": {
            "threshold": threshold,
            "points": int(spike.sum()),
            "share_of_points": float(spike.mean()),
            "transitions_share": _stats(share),
            "mixture": _stats(jmap.mixture[spike]),
            "data_distance_m": _stats(jmap.data_distance[spike]),
            "gaussian_distance": _stats(jmap.gaussian_distance[spike]),
            "second_weight": _stats(jmap.second_weight[spike]),
            "second_weight_elsewhere": _stats(jmap.second_weight[~spike]),
        },
        "by_data_distance": bands,
    }


def split_summary(split: JerkSplit) -> dict:
    """Largest |v|, |a|, |j|, |j_A|, |j_h| of a :class:`JerkSplit`; all five at the worst |j|."""
    norms = {
        name: np.linalg.norm(getattr(split, name), axis=-1)
        for name in ("velocity", "acceleration", "jerk", "mixture", "transitions")
    }
    worst = int(norms["jerk"].argmax())
    return {
        "max": {name: float(value.max()) for name, value in norms.items()},
        "at_worst_jerk": {name: float(value[worst]) for name, value in norms.items()},
    }
