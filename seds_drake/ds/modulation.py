"""Obstacle modulation of a learned flow, with its exact time derivatives up to snap.

The flow ``F(xi)``, a SEDS ``s f(xi)``, is modulated around the grown convex
obstacles of an :class:`~seds_drake.ds.obstacles.ObstacleField`
(Khansari-Zadeh and Billard 2012; Huber, Billard and Slotine 2019):

    xi_dot = M(xi) F(xi),      M = M_1 M_2 ... M_N,
    M_i = E_i D_i E_i^-1 = lambda_e I + (lambda_n - lambda_e) r_i n_i^T / (n_i^T r_i),

with ``r_i = xi - c_i`` the reference direction (from the obstacle's centre),
``n_i = grad Gamma_i`` its normal, the tangent plane ``n_i^perp`` as the other
columns of ``E_i`` (the closed form needs no tangent basis) and the
eigenvalues ``lambda_n = 1 - mu_i``, ``lambda_e = 1 + mu_i``,

    mu_i = w_i * a_i * psi(Gamma_i) / Gamma_i^rho,

- ``w_i = prod_{j != i} (Gamma_j - 1)^2 / ((Gamma_i - 1)^2 + (Gamma_j - 1)^2)``,
  the weights of several obstacles (Khansari-Zadeh and Billard's, squared: 1
  for one obstacle; 1 on i's boundary, where every other w_j is 0; in [0, 1]
  and defined inside a grown margin too);
- ``a_i = d^2 / (d^2 + ((Gamma_i - 1) L_i)^2)``, ``d = |xi - xi*|`` and ``L_i``
  the obstacle's largest semi-axis: the attractor factor.  It is 0 at the
  attractor, so ``M = I + O(d^2)`` there (the attractor and the linearisation
  about it are kept, even next to an obstacle), and 1 on every boundary point
  but the attractor;
- ``psi`` is 1 at Gamma <= 1 and falls to 0 at ``Gamma = gamma_cutoff`` by a
  degree-9 smooth step (C^4 at both ends), beyond which the modulation
  vanishes exactly: far from every obstacle the flow is F itself.

Inside a grown surface (a tracked TCP in its margin, ``Gamma_i < 1``) ``M_i`` is
replaced by :func:`margin_map`, applied after the other obstacles' maps: the
tangent part of ``M_i`` and a normal velocity ``d Gamma_i / dt > 0`` for every
``F != 0``, blended on ``cos(n_i, v)`` from the reversal of an inward v to a
non-reversing map for an outward one; at ``Gamma >= 1`` nothing changes.

With a speed limit (a :class:`~seds_drake.ds.speed_limit.SpeedLimitedSEDS`), its time
scaling of :mod:`seds_drake.ds.speed_limit` is applied to the modulated flow:
``xi_dot = sigma(|M F|) M F``.  A positive scalar factor changes the pace, not
the paths, so ``M (sigma(|F|) F)`` and ``sigma(|M F|) M F`` move along the same
paths (those of ``M F``, with every guarantee), but only the latter keeps the
speed below ``v_max`` near obstacles, where M can nearly double it.  Far from
every obstacle both are SpeedLimitedSEDS's flow.

Because every obstacle's Gamma is homogeneous of degree 1 about its centre,
``n_i^T r_i = Gamma_i`` and ``M_i v = (1 + mu_i) v - 2 mu_i r_i (n_i . v) / Gamma_i``.
docs/design/obstacles.md gives what is guaranteed and why.

Derivatives.  ``xi^(n+1) = d^n/dt^n [M F](xi(t))`` needs the time derivatives
of M and F along the *modulated* path, which is not F's own path, so F's
derivatives along its own flow do not suffice: F is evaluated on a curve.
Here every quantity is a truncated Taylor series in t (normalised
coefficients ``c_k = x^(k) / k!``) and the ODE's series is built one
coefficient at a time (``xi_{k+1} = (M F)_k / (k + 1)``), the classical
Taylor-series method, with series products, quotients, real powers and
exponentials (:func:`series_mul`, :func:`series_div`, :func:`series_pow`,
:func:`series_exp`).  It is exact (no truncation error in the derivatives
it returns).  The batched numpy path here is the reference of the compiled
kernel :func:`seds_drake.kernels.modulation.point_derivatives`, which a
single point runs on.
"""

from __future__ import annotations

import math

import numpy as np

from seds_drake.core.validation import (
    as_int,
    as_number,
    as_points,
    as_positive,
    as_scale,
    as_vector,
)
from seds_drake.ds.obstacles import ObstacleField
from seds_drake.ds.seds import SEDS
from seds_drake.ds.speed_limit import SHARPNESS, SpeedLimitedSEDS, check_max_speed
from seds_drake.kernels import modulation as _kernel

__all__ = [
    "DEFAULT_GAMMA_CUTOFF",
    "ModulatedSEDS",
    "modulated_derivatives",
    "modulate",
    "nearness",
    "series_div",
    "series_exp",
    "series_mul",
    "series_pow",
    "taylor_derivatives",
]

#: Gamma beyond which an obstacle no longer modulates the flow.
DEFAULT_GAMMA_CUTOFF = _kernel.DEFAULT_GAMMA_CUTOFF
_FACT = np.array([math.factorial(n) for n in range(6)], dtype=float)


# --------------------------------------------------------------------- Taylor arithmetic
# Series are arrays with the coefficient axis first: a[k] = (d^k a / dt^k) / k!.


def series_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cauchy product ``(ab)_k = sum_j a_j b_{k-j}`` (broadcasting the trailing axes)."""
    n = min(len(a), len(b))
    out = np.zeros(np.broadcast_shapes(a.shape[1:], b.shape[1:]))[None].repeat(n, 0)
    for k in range(n):
        for j in range(k + 1):
            out[k] = out[k] + a[j] * b[k - j]
    return out


def series_div(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``q = a / b``: ``q_k = (a_k - sum_{j=1..k} b_j q_{k-j}) / b_0``."""
    n = min(len(a), len(b))
    out = np.zeros(np.broadcast_shapes(a.shape[1:], b.shape[1:]))[None].repeat(n, 0)
    for k in range(n):
        acc = a[k] + 0.0
        for j in range(1, k + 1):
            acc = acc - b[j] * out[k - j]
        out[k] = acc / b[0]
    return out


def series_pow(a: np.ndarray, alpha: float) -> np.ndarray:
    """``a^alpha`` for ``a_0 > 0``.

    ``p_k = sum_{j=1..k} ((alpha + 1) j - k) a_j p_{k-j} / (k a_0)``.
    """
    out = np.zeros_like(a)
    out[0] = a[0] ** alpha
    for k in range(1, len(a)):
        acc = np.zeros_like(a[0])
        for j in range(1, k + 1):
            acc = acc + ((alpha + 1.0) * j - k) * a[j] * out[k - j]
        out[k] = acc / (k * a[0])
    return out


def series_exp(a: np.ndarray) -> np.ndarray:
    """``exp(a)``: ``e_k = sum_{j=1..k} j a_j e_{k-j} / k``."""
    out = np.zeros_like(a)
    out[0] = np.exp(a[0])
    for k in range(1, len(a)):
        acc = np.zeros_like(a[0])
        for j in range(1, k + 1):
            acc = acc + j * a[j] * out[k - j]
        out[k] = acc / k
    return out


def _ipow(a: np.ndarray, n: int) -> np.ndarray:
    """``a^n`` for an integer n >= 1, by products (a_0 may be 0)."""
    out = a
    for _ in range(n - 1):
        out = series_mul(out, a)
    return out


def _const(value, like: np.ndarray) -> np.ndarray:
    """The constant series ``value`` shaped like the series ``like``."""
    out = np.zeros_like(like)
    out[0] = value
    return out


def _shifted(X: np.ndarray, c: np.ndarray) -> np.ndarray:
    """The series ``X - c`` for a constant c (broadcast against X's trailing axes)."""
    out = np.broadcast_to(X, (len(X),) + np.broadcast_shapes(X.shape[1:], np.shape(c))).copy()
    out[0] -= c
    return out


# ------------------------------------------------------------------------ flows on series


def seds_series(model: SEDS, X: np.ndarray, s: float) -> np.ndarray:
    """``s f(xi(t))`` as a series for a series ``X`` (n, N, d) of model coordinates."""
    mu, prec, A, b, log_norm, _ = model.kernel_arrays()
    E = _shifted(X[:, :, None, :], mu)  # (n, N, K, d)
    PE = np.einsum("kij,mnkj->mnki", prec, E)
    l = -0.5 * series_mul(E, PE).sum(axis=-1)
    l[0] += log_norm
    ref = l[0].argmax(axis=1)
    rows = np.arange(l.shape[1])
    u = l - l[:, rows, ref][:, :, None]
    w = series_exp(u)
    h = series_div(w, w.sum(axis=-1)[..., None])  # (n, N, K)
    Y = np.einsum("kij,mnj->mnki", A, X)
    Y[0] += b
    return s * series_mul(h[..., None], Y).sum(axis=2)


def speed_limit_series(
    F: np.ndarray, v_max: float, near: np.ndarray | None = None, v_surface: float = math.inf
) -> np.ndarray:
    """``sigma F`` with ``sigma = (1 + (|F|^2 / v^2)^p)^(-1/(2p))`` on a series F.

    ``v = v_max``, or with ``near`` (the series of :func:`nearness`) and a finite
    ``v_surface``: ``1 / v = (1 - near) / v_max + near / v_surface``.
    """
    if near is not None and math.isfinite(v_surface):
        inv_max = 0.0 if math.isinf(v_max) else 1.0 / v_max
        inv = (1.0 / v_surface - inv_max) * near
        inv[0] += inv_max
        z = series_mul(series_mul(F, F).sum(axis=-1), series_mul(inv, inv))
    elif math.isinf(v_max):
        return F
    else:
        z = series_mul(F, F).sum(axis=-1) / (v_max * v_max)
    w = _ipow(z, SHARPNESS)
    w[0] += 1.0
    sigma = series_pow(w, -0.5 / SHARPNESS)
    return series_mul(sigma[..., None], F)


def _smooth_step(t: np.ndarray) -> np.ndarray:
    """``S(t) = t^5 (126 - 420 t + 540 t^2 - 315 t^3 + 70 t^4)`` on a series (C^4 at 0 and 1)."""
    t2 = series_mul(t, t)
    t4 = series_mul(t2, t2)
    t5 = series_mul(t4, t)
    poly = _const(126.0, t) - 420.0 * t + 540.0 * t2 - 315.0 * series_mul(t2, t) + 70.0 * t4
    return series_mul(t5, poly)


def modulate(
    X: np.ndarray,
    V: np.ndarray,
    packed: tuple[np.ndarray, ...],
    attractor: np.ndarray,
    rho: float = 1.0,
    gamma_cutoff: float = DEFAULT_GAMMA_CUTOFF,
) -> np.ndarray:
    """``M(xi(t)) V(t)`` on series X, V (n, N, 3) for the obstacles ``packed``.

    ``packed`` is :meth:`ObstacleField.packed` (in the coordinates of X).
    """
    kind, centre, rot, axes, power, size = packed
    n_obs = len(kind)
    if n_obs == 0:
        return V
    R, S, gam = _gamma_series(X, packed)
    dx = _shifted(X, attractor)
    d2 = series_mul(dx, dx).sum(axis=-1)
    mus, was, srhos = [], [], []
    for i in range(n_obs):
        g1 = gam[i] - _const(1.0, gam[i])
        g1sq = series_mul(g1, g1)
        w = _const(1.0, g1)
        for j in range(n_obs):
            if j != i:
                gj = gam[j] - _const(1.0, gam[j])
                gjsq = series_mul(gj, gj)
                w = series_mul(w, series_div(gjsq, g1sq + gjsq))
        gl = g1 * size[i]
        a = series_div(d2, d2 + series_mul(gl, gl))
        psi = _psi_series(gam[i], gamma_cutoff)
        wa = series_mul(w, a)
        srho = series_pow(S[i], -rho * 0.5 / power[i])
        mu = series_mul(wa, series_mul(psi, srho))
        mus.append(mu)
        was.append(wa)
        srhos.append(srho)
    # M_1 ... M_N, innermost first; an obstacle whose margin holds the point (Gamma_i < 1:
    # one at most for disjoint grown obstacles) is applied last, by its margin map
    inside = [gam[i][0] < 1.0 for i in range(n_obs)]
    for i in reversed(range(n_obs)):
        p = int(power[i])
        u = (R[i] @ rot[i]) / axes[i]
        vt = (V @ rot[i]) / axes[i]
        if kind[i] == 2:
            q = series_mul(u[..., 0], u[..., 0]) + series_mul(u[..., 1], u[..., 1])
            num = series_mul(u[..., 0], vt[..., 0]) + series_mul(u[..., 1], vt[..., 1])
            if p > 1:
                num = series_mul(_ipow(q, p - 1), num)
            num = num + series_mul(_ipow(u[..., 2], 2 * p - 1), vt[..., 2])
        else:
            num = sum(series_mul(_ipow(u[..., k], 2 * p - 1), vt[..., k]) for k in range(3))
        ndot = series_div(num, S[i])  # (n_i . v) / Gamma_i
        mu = mus[i][..., None]
        step = V + series_mul(mu, V) - 2.0 * series_mul(series_mul(mu, ndot[..., None]), R[i])
        V = np.where(inside[i][..., None], V, step) if inside[i].any() else step
    for i in reversed(range(n_obs)):
        if inside[i].any():
            with np.errstate(all="ignore"):  # the rows outside the margin are discarded
                step = margin_map(
                    R[i], V, S[i], mus[i], was[i], srhos[i], kind[i], int(power[i]), rot[i],
                    axes[i], rho,
                )  # fmt: skip
            V = np.where(inside[i][..., None], step, V)
    return V


def _gamma_series(X: np.ndarray, packed) -> tuple[list, list, list]:
    """Per obstacle: the series of ``r_i = xi - c_i``, ``S_i`` and ``Gamma_i = S_i^(1/(2p))``."""
    kind, centre, rot, axes, power, _ = packed
    R, S, gam = [], [], []
    for i in range(len(kind)):
        r = _shifted(X, centre[i])
        u = (r @ rot[i]) / axes[i]
        p = int(power[i])
        if kind[i] == 2:
            q = series_mul(u[..., 0], u[..., 0]) + series_mul(u[..., 1], u[..., 1])
            s = _ipow(q, p) + _ipow(u[..., 2], 2 * p)
        else:
            s = sum(_ipow(u[..., k], 2 * p) for k in range(3))
        R.append(r)
        S.append(s)
        gam.append(series_pow(s, 0.5 / p))
    return R, S, gam


def _psi_series(gam: np.ndarray, gamma_cutoff: float) -> np.ndarray:
    """``psi(Gamma)``: 1 at Gamma <= 1, a degree-9 smooth step down to 0 at the cutoff."""
    g1 = gam - _const(1.0, gam)
    t = g1 / (gamma_cutoff - 1.0)
    psi = _const(1.0, t) - _smooth_step(t)
    psi = np.where(t[0] < 1.0, psi, 0.0)  # beyond the cutoff
    return np.where(t[0] > 0.0, psi, _const(1.0, t))  # inside the grown surface


def nearness(X: np.ndarray, packed, gamma_cutoff: float = DEFAULT_GAMMA_CUTOFF) -> np.ndarray:
    """``near = 1 - prod_i (1 - psi(Gamma_i))`` on a series X (n, N, 3): (n, N).

    1 on and inside every grown surface, 0 from ``Gamma_i = gamma_cutoff`` of every
    obstacle on, smooth (C^4) in between; the speed limit's blend near the obstacles.
    """
    far = _const(1.0, X[..., 0])
    for g in _gamma_series(X, packed)[2]:
        far = series_mul(far, _const(1.0, g) - _psi_series(g, gamma_cutoff))
    return _const(1.0, far) - far


def margin_map(R, V, S, mu, wa, srho, kind, p, rot, axes, rho) -> np.ndarray:
    """One obstacle's map of a series V inside its grown margin (Gamma < 1), on series.

    ``(1 + mu) (v - r s / Gamma) + nu r / Gamma`` with ``s = n . v``: the tangent part
    of ``M_i``, and the normal velocity ``nu = d Gamma / dt > 0`` of
    :data:`~seds_drake.kernels.modulation.MARGIN_BLEND` (docs/design/obstacles.md):

        nu = (1 - beta) (-l_in s) + beta l_out sqrt(s^2 + eps^2 |n|^2 |v|^2),
        l_in = mu - 1 + Gamma^-rho u^4 / (e^3 + u^3),  e = 1 - Gamma^rho,  u = 1 - w a,

    ``beta`` a smooth step of ``cos(n, v)`` from 0 (at or below ``MARGIN_BLEND[0]``) to
    1 (from ``MARGIN_BLEND[1]`` on).  ``R``, ``V`` (n, N, 3); ``S``, ``mu``, ``wa``
    (= w a), ``srho`` (= Gamma^-rho) (n, N); the obstacle's kind, p, R and semi-axes.
    """
    u = (R @ rot) / axes
    vb = V @ rot  # v in body axes
    if kind == 2:
        q = series_mul(u[..., 0], u[..., 0]) + series_mul(u[..., 1], u[..., 1])
        g = [u[..., 0], u[..., 1]]
        if p > 1:
            g = [series_mul(_ipow(q, p - 1), gk) for gk in g]
        g.append(_ipow(u[..., 2], 2 * p - 1))
    else:
        g = [_ipow(u[..., k], 2 * p - 1) for k in range(3)]
    g = [gk / axes[k] for k, gk in enumerate(g)]  # grad S / (2p) in body axes
    num = sum(series_mul(gk, vb[..., k]) for k, gk in enumerate(g))  # = S (n . v) / Gamma
    gg = sum(series_mul(gk, gk) for gk in g)
    P = series_mul(gg, series_mul(V, V).sum(axis=-1))  # (S |n| |v| / Gamma)^2
    cos = series_mul(num, series_pow(P, -0.5))
    lo, hi = _kernel.MARGIN_BLEND
    tb = (cos - _const(lo, cos)) / (hi - lo)
    beta = _smooth_step(tb)
    beta = np.where(tb[0] > 0.0, beta, 0.0)
    beta = np.where(tb[0] < 1.0, beta, _const(1.0, tb))
    e = _const(1.0, S) - series_pow(S, rho * 0.5 / p)
    un = _const(1.0, wa) - wa
    u3 = _ipow(un, 3)
    l_in = mu - _const(1.0, mu) + series_div(series_mul(srho, series_mul(u3, un)), _ipow(e, 3) + u3)
    root = series_pow(series_mul(num, num) + _kernel.MARGIN_TANGENT**2 * P, 0.5)
    nu = series_mul(_const(1.0, beta) - beta, -series_mul(l_in, num))
    nu = nu + _kernel.MARGIN_OUT * series_mul(beta, root)
    coef = series_div(series_mul(_const(1.0, mu) + mu, num) - nu, S)  # ((1 + mu) s - nu) / Gamma
    return V + series_mul(mu[..., None], V) - series_mul(coef[..., None], R)


# ------------------------------------------------------------------------------ the model


class ModulatedSEDS:
    """A SEDS flow (optionally speed-limited) modulated around obstacles.

    Like :class:`~seds_drake.ds.speed_limit.SpeedLimitedSEDS` it has ``predict``,
    ``derivatives`` and ``attractor_``, so it stands in for a SEDS model in
    :func:`seds_drake.ds.rollout.rollout`.  It works in the model's
    coordinates ``xi = p - target + attractor``; the obstacles are given in the
    robot frame and shifted accordingly.

    Parameters
    ----------
    model : SEDS or SpeedLimitedSEDS
        The flow to modulate; a SpeedLimitedSEDS's ``max_speed`` bounds the
        modulated flow's speed (the time scaling applied after the modulation).
    field : ObstacleField
        The grown obstacles, robot frame.
    target : array (3,)
        The robot-frame target position the flow converges to.
    rho : float
        Decay exponent of the eigenvalues in Gamma (> 0; 1 by default).
    gamma_cutoff : float
        Gamma (> 1) at which an obstacle's modulation reaches exactly 0.
    allow_overlap : bool
        The guarantees need disjoint grown obstacles, so overlapping ones are
        an error unless this is True (then the flow may cross the grown
        boundary near where two boundaries meet: docs/design/obstacles.md).
    check_target : bool
        Refuse a ``target`` inside a grown obstacle (default); False for a
        nominal target that callers replace (:meth:`shifted`) and check themselves.
    surface_speed : float or None
        The speed limit on a grown surface, m/s in model units (> 0): the limit
        of the time scaling becomes ``v(xi)`` with
        ``1 / v = (1 - near) / max_speed + near / surface_speed`` and ``near``
        of :func:`nearness` (1 on a grown surface, 0 from ``gamma_cutoff`` on),
        so the flow slows where the modulation bends it most; the paths are
        those of ``M F`` still.  None: the constant ``max_speed``.
    """

    def __init__(
        self,
        model,
        field: ObstacleField,
        target,
        rho: float = 1.0,
        gamma_cutoff: float = DEFAULT_GAMMA_CUTOFF,
        allow_overlap: bool = False,
        check_target: bool = True,
        surface_speed: float | None = None,
    ) -> None:
        max_speed = math.inf
        if isinstance(model, SpeedLimitedSEDS):
            for name in ("max_acceleration", "max_jerk"):
                if math.isfinite(getattr(model, name, math.inf)):
                    raise ValueError(
                        f"ModulatedSEDS applies a SpeedLimitedSEDS's max_speed only; its {name} "
                        "bound would not hold for the modulated flow: pass a speed limit alone"
                    )
            model, max_speed = model.model, model.max_speed
        if not isinstance(model, SEDS) or not hasattr(model, "A_"):
            raise ValueError("ModulatedSEDS needs a SEDS model with parameters")
        if model.n_features_in_ != 3:
            raise ValueError(f"obstacle modulation needs a 3-D model, got d={model.n_features_in_}")
        if not isinstance(field, ObstacleField):
            raise ValueError("field must be an ObstacleField")
        self.model = model
        self.max_speed = check_max_speed(max_speed)
        self.surface_speed = (
            math.inf if surface_speed is None else as_positive(surface_speed, "surface_speed")
        )
        self.field = field
        self.target = as_vector(target, 3, "target")
        self.rho = as_number(rho, "rho", minimum=0.0, strict_minimum=True)
        self.gamma_cutoff = as_number(
            gamma_cutoff, "gamma_cutoff", minimum=1.0, strict_minimum=True
        )
        self.offset = model.attractor_ - self.target
        self.packed = field.packed(self.offset)
        reason = field.inside(self.target, "target") if check_target else None
        if reason is not None:
            raise ValueError(reason)
        if not allow_overlap:
            pairs = field.overlapping_pairs()
            if pairs:
                a, b = pairs[0]
                raise ValueError(
                    f"grown obstacles {a!r} and {b!r} overlap (grown by {field.grow_m:g} m): the "
                    "modulation keeps its guarantee only for disjoint ones; merge them into one "
                    "convex obstacle, move them apart or reduce obstacle_margin_m"
                )

    @property
    def attractor_(self) -> np.ndarray:
        return self.model.attractor_

    @property
    def n_features_in_(self) -> int:
        return 3

    def to_model(self, position) -> np.ndarray:
        """Robot-frame positions to model coordinates."""
        return np.asarray(position, dtype=float) + self.offset

    def gamma(self, x) -> np.ndarray:
        """Gamma of every obstacle at model-coordinate points ``x`` (..., 3)."""
        return self.field.gamma(np.asarray(x, dtype=float) - self.offset)

    def flow_series(self, X: np.ndarray, scale: float, packed=None) -> np.ndarray:
        """``M F`` on a series X (n, N, 3) (``packed``: :attr:`packed` by default)."""
        packed = self.packed if packed is None else packed
        F = seds_series(self.model, X, scale)
        V = modulate(X, F, packed, self.model.attractor_, self.rho, self.gamma_cutoff)
        near = None if math.isinf(self.surface_speed) else nearness(X, packed, self.gamma_cutoff)
        return speed_limit_series(V, self.max_speed, near, self.surface_speed)

    def predict(self, x, scale: float = 1.0) -> np.ndarray:
        """Velocity of the modulated flow at ``x`` (N, 3) or (3,)."""
        return self.derivatives(x, 1, scale)[0]

    def derivatives(self, x, order: int = 3, scale: float = 1.0) -> np.ndarray:
        """Velocity .. snap of the modulated flow along its own paths.

        Returns an array (order, N, 3), or (order, 3) for one point; see
        :func:`modulated_derivatives`.
        """
        x, single = as_points(x, "x", 3)
        order = as_int(order, "order", minimum=1, maximum=4)
        s = as_scale(scale)
        if single:
            return self.point_derivatives(x, self.packed, order, s)
        out = self.reference_derivatives(x[None] if single else x, order, s)
        return out[:, 0] if single else out

    def shifted(self, target) -> tuple[np.ndarray, ...]:
        """The packed obstacles in the model coordinates of another ``target`` (3,)."""
        kind, centre, rot, axes, power, size = self.packed
        shift = np.asarray(target, dtype=float) - self.target
        return kind, centre - shift, rot, axes, power, size

    def point_derivatives(self, x: np.ndarray, packed, order: int, scale: float) -> np.ndarray:
        """Derivatives (order, 3) at one model point ``x`` for ``packed`` obstacles, unchecked.

        The compiled kernel (:meth:`reference_derivatives` is its numpy
        reference); ``packed`` is :attr:`packed` or :meth:`shifted` (for a target
        other than the one given).
        """
        out = np.empty((order, 3))
        mu, prec, A, b, log_norm, _ = self.model.kernel_arrays()
        _kernel.point_derivatives(
            np.ascontiguousarray(x, dtype=float), order, scale, self.max_speed,
            self.surface_speed, mu, prec, A, b, log_norm, *packed, self.model.attractor_,
            self.rho, self.gamma_cutoff, out,
        )  # fmt: skip
        return out

    def reference_derivatives(
        self, x: np.ndarray, order: int, scale: float, packed=None
    ) -> np.ndarray:
        """The numpy Taylor-series path for rows ``x`` (N, 3): (order, N, 3)."""
        return taylor_derivatives(lambda X: self.flow_series(X, scale, packed), x, order)


def taylor_derivatives(flow_series, x: np.ndarray, order: int) -> np.ndarray:
    """Time derivatives 1..order of the flow ``x' = g(x)`` along its own paths, exactly.

    Parameters
    ----------
    flow_series : callable
        ``g`` on a Taylor series: given the series ``X`` (n, N, d) of a curve
        (normalised coefficients), the series (n, N, d) of ``g(X(t))`` (its
        coefficient k may depend only on X's coefficients <= k, as every
        composition of the ``series_*`` operations does).  E.g.
        ``lambda X: modulate(X, my_flow(X), field.packed(), attractor)`` for
        any flow ``my_flow`` written with them.
    x : array (N, d)
    order : int

    Returns
    -------
    array (order, N, d)
        ``x', x'', ..`` at ``x`` (the Taylor-series method: ``X_{k+1} = g(X)_k / (k + 1)``).
    """
    X = np.zeros((order + 1,) + x.shape)
    X[0] = x
    for k in range(order):
        X[k + 1] = flow_series(X[: k + 1])[k] / (k + 1)
    return X[1:] * _FACT[1 : order + 1, None, None]


def modulated_derivatives(
    model, field: ObstacleField, target, position, order: int = 4, scale: float = 1.0, **kw
) -> np.ndarray:
    """Derivatives (order, 3) of the modulated flow at a robot-frame ``position`` (3,).

    A convenience for one call: builds :class:`ModulatedSEDS` (``kw``: rho,
    gamma_cutoff) and evaluates it at ``position - target + attractor``.
    """
    flow = ModulatedSEDS(model, field, target, **kw)
    return flow.derivatives(flow.to_model(position), order, scale)
