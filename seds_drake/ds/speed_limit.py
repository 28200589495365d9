"""A speed limit for SEDS, and bounds on its acceleration and jerk, with exact derivatives.

:class:`SpeedLimitedSEDS` time-scales a SEDS flow so that its speed stays
below ``v_max`` (:func:`speed_limited_derivatives`; the scaling, its
derivatives by Faa di Bruno's formula and the stability argument are in
:mod:`seds_drake.ds.time_scaling`, whose public names this module
re-exports), and optionally bounds the frozen scaling's acceleration and jerk
(:func:`bounded_time_scaled_derivatives`, :func:`bounded_derivatives`,
:func:`derivative_peaks`).  docs/design/speed-limit.md gives the arguments.
"""

from __future__ import annotations

import math

import numpy as np

from seds_drake.core.validation import as_array, as_positive
from seds_drake.ds.seds import SEDS
from seds_drake.ds.time_scaling import (
    SHARPNESS,
    check_joint_speed_limits,
    check_max_speed,
    compose_time_derivatives,
    joint_speed_limited_references,
    speed_factor,
    time_derivatives_of_factor,
    time_scaled_derivatives,
)
from seds_drake.kernels import seds as _seds_kernels
from seds_drake.kernels import speed_limit as _kernel

__all__ = [
    "SHARPNESS",
    "SpeedLimitedSEDS",
    "bounded_derivatives",
    "bounded_factor",
    "bounded_time_scaled_derivatives",
    "check_joint_speed_limits",
    "check_limit",
    "check_max_speed",
    "derivative_peaks",
    "flow_derivatives",
    "flow_orders_needed",
    "joint_speed_limited_references",
    "speed_factor",
    "speed_limited_derivatives",
    "time_scaled_derivatives",
]


def speed_limited_derivatives(
    model: SEDS, x, order: int = 3, scale: float = 1.0, max_speed: float | None = None
) -> np.ndarray:
    """Velocity .. snap of the speed-limited flow ``xi_dot = sigma(xi) s f(xi)``.

    Parameters
    ----------
    model : SEDS
        A model with parameters.
    x : array of shape (N, d) or (d,)
        Positions in model coordinates ``xi``.
    order : int
        Number of derivatives, 1 (velocity) to 4 (up to snap).
    scale : float
        Speed factor s of the motion generator (finite, as for
        ``SEDS.derivatives``); it scales f before sigma.
    max_speed : float > 0, inf or None
        Bound ``v_max`` on the speed ``|xi_dot|`` (m/s); None or inf gives
        exactly ``model.derivatives(x, order, scale)``.

    Returns
    -------
    array of shape (order, N, d), or (order, d) for a single point
        ``out[n - 1]`` is the n-th time derivative of xi along the limited flow.
    """
    v_max = check_max_speed(max_speed)
    # SEDS.derivatives validates x, order and scale
    flow = model.derivatives(x, order, scale)
    if math.isinf(v_max):
        return flow
    if flow.ndim == 2:
        # one point: numpy's per-call overhead would dominate the composition
        out = np.empty_like(flow)
        _kernel.time_scaling(flow, order, v_max, out)
        return out
    return time_scaled_derivatives(flow, v_max)


class SpeedLimitedSEDS:
    """A SEDS model whose speed is bounded by the time scaling of :mod:`seds_drake.ds.speed_limit`.

    It has the methods of a SEDS model that evaluate the flow (``predict``,
    ``derivatives``) and its ``attractor_``, so that it can stand in for one
    in :func:`seds_drake.ds.rollout.rollout` and the studies.

    Parameters
    ----------
    model : SEDS
        A model with parameters.
    max_speed : float > 0, inf or None
        Bound on ``|xi_dot|`` (m/s) of the scaled flow; None or inf for none.
    max_acceleration, max_jerk : float > 0, inf or None
        Bounds (m/s^2, m/s^3) of the frozen scaling's acceleration and jerk
        (:func:`bounded_time_scaled_derivatives`); None or inf for none.
    """

    def __init__(
        self, model: SEDS, max_speed: float | None, max_acceleration=None, max_jerk=None
    ) -> None:
        if not isinstance(model, SEDS) or not hasattr(model, "A_"):
            raise ValueError("SpeedLimitedSEDS needs a SEDS model with parameters")
        self.model = model
        self.max_speed, self.max_acceleration, self.max_jerk = _limits(
            max_speed, max_acceleration, max_jerk
        )
        self._bounded = math.isfinite(self.max_acceleration) or math.isfinite(self.max_jerk)

    @property
    def attractor_(self) -> np.ndarray:
        return self.model.attractor_

    @property
    def n_features_in_(self) -> int:
        return self.model.n_features_in_

    def __repr__(self) -> str:
        text = f"SpeedLimitedSEDS({self.model!r}, max_speed={self.max_speed:g}"
        if self._bounded:
            text += f", max_acceleration={self.max_acceleration:g}, max_jerk={self.max_jerk:g}"
        return text + ")"

    def predict(self, x, scale: float = 1.0) -> np.ndarray:
        """Velocity ``sigma s f(xi)`` of the limited flow, shape of ``x``.

        The first order of :meth:`derivatives` (the same numbers to the last bit).
        """
        if math.isinf(self.max_speed) and not self._bounded:
            return self.model.predict(x, scale)
        return self.derivatives(x, 1, scale)[0]

    def derivatives(self, x, order: int = 3, scale: float = 1.0) -> np.ndarray:
        """See :func:`speed_limited_derivatives` and :func:`bounded_derivatives`."""
        if self._bounded:
            return bounded_derivatives(
                self.model, x, order, scale, self.max_speed, self.max_acceleration, self.max_jerk
            )
        return speed_limited_derivatives(self.model, x, order, scale, self.max_speed)


# ------------------------------------------------------------ acceleration and jerk bounds


def check_limit(value, name: str) -> float:
    """A bound as a float in (0, inf]; None means none (inf).

    Raises
    ------
    ValueError
        Naming ``name`` if it is not a number > 0.
    """
    if value is None:
        return math.inf
    return as_positive(value, name, allow_inf=True)


def flow_orders_needed(order: int, max_acceleration=None, max_jerk=None) -> int:
    """How many derivatives of F's flow the first ``order`` ones of the bounded flow need.

    The factor sigma of :func:`bounded_time_scaled_derivatives` reads ``y''`` when the
    acceleration is bounded and ``y'''`` when the jerk is, and the n-th derivative of the
    bounded flow needs sigma's first n - 1 derivatives along the flow: ``order`` plus
    0, 1 or 2.
    """
    if math.isfinite(check_limit(max_jerk, "max_jerk")):
        return order + 2
    if math.isfinite(check_limit(max_acceleration, "max_acceleration")):
        return order + 1
    return order


def flow_derivatives(model: SEDS, x, m: int, scale: float = 1.0) -> np.ndarray:
    """``y', .., y^(m)`` (m, N, d) of the scaled flow at points x (N, d), m = 1 to 6.

    :meth:`SEDS.derivatives` stops at snap; the bounded flow's snap needs the flow's
    6th derivative.  The same recursion (the compiled batch kernel) on the binomial
    table :data:`seds_drake.kernels.speed_limit.BINOM`.
    """
    if not isinstance(m, int | np.integer) or not 1 <= m <= 6:
        raise ValueError(f"m must be an integer 1..6, got {m!r}")
    x = as_array(x, "x")
    model.derivatives(x[:1] if x.ndim == 2 else x, 1, scale)  # validates the model, x, scale
    if x.ndim != 2:
        raise ValueError(f"x must have shape (N, d), got {x.shape}")
    arrays = tuple(model.kernel_arrays())[:-1]
    rows = np.empty((x.shape[0], m, x.shape[1]))
    _seds_kernels.batch_derivatives(
        np.ascontiguousarray(x), int(m), float(scale), *arrays, _kernel.BINOM, rows
    )
    return np.ascontiguousarray(rows.transpose(1, 0, 2))


def _jet_dot(a: list, b: list, k_max: int) -> list:
    """Taylor coefficients (..,) of ``a . b`` from those of two vector series (.., d)."""
    return [
        sum(np.einsum("...i,...i->...", a[i], b[k - i]) for i in range(k + 1))
        for k in range(k_max + 1)
    ]


def _jet_power(f: list, alpha: float, k_max: int) -> list:
    """Taylor coefficients of ``f^alpha`` (f_0 > 0) by ``f u' = alpha f' u``."""
    u = [f[0] ** alpha]
    for k in range(1, k_max + 1):
        acc = np.zeros_like(f[0])
        for j in range(1, k + 1):
            acc = acc + (alpha * j - (k - j)) * f[j] * u[k - j]
        u.append(acc / (k * f[0]))
    return u


def _bounded_sigma(y: np.ndarray, k_max: int, v_max: float, a_max: float, j_max: float) -> list:
    """sigma and its first ``k_max`` derivatives along F's flow (in tau), each (..,).

    ``sigma = w^(-1/4)``, ``w = (|y'|/v)^4 + (|y''|/a)^2 + (1 + (|y'''|/j)^2)^(2/3)``; the
    Taylor series of w along the flow follows from those of ``y^(n)``, whose k-th
    coefficient is ``y^(n + k) / k!``.
    """

    def series(n):
        return [y[n - 1 + k] / math.factorial(k) for k in range(k_max + 1)]

    w = [np.zeros(y.shape[1:-1]) for _ in range(k_max + 1)]
    if math.isfinite(v_max):
        z = [c / v_max**2 for c in _jet_dot(series(1), series(1), k_max)]
        w = [w[k] + sum(z[i] * z[k - i] for i in range(k + 1)) for k in range(k_max + 1)]
    if math.isfinite(a_max):
        q = _jet_dot(series(2), series(2), k_max)
        w = [w[k] + q[k] / a_max**2 for k in range(k_max + 1)]
    if math.isfinite(j_max):
        q = [c / j_max**2 for c in _jet_dot(series(3), series(3), k_max)]
        q[0] = q[0] + 1.0
        p = _jet_power(q, 2.0 / 3.0, k_max)
        w = [w[k] + p[k] for k in range(k_max + 1)]
    else:
        w[0] = w[0] + 1.0
    s = _jet_power(w, -0.25, k_max)
    return [math.factorial(k) * s[k] for k in range(k_max + 1)]


def _compose(y: np.ndarray, sigma: list, order: int) -> np.ndarray:
    """The Faa di Bruno composition ``xi(t) = y(tau(t))``, ``tau' = sigma``: (order, .., d)."""
    return compose_time_derivatives(y, time_derivatives_of_factor(sigma, order), order)


def bounded_factor(flow_derivatives, max_speed=None, max_acceleration=None, max_jerk=None):
    """The time-scaling factor sigma in (0, 1] of the bounded flow at each point.

    ``sigma = w^(-1/4)`` with ``w = (|y'|/v)^4 + (|y''|/a)^2 + (1 + (|y'''|/j)^2)^(2/3)``
    (a term is left out, or is 1 for the jerk, when its bound is None or inf), so
    ``sigma |y'| < v``, ``sigma^2 |y''| < a`` and ``sigma^3 |y'''| <= j``.

    Parameters
    ----------
    flow_derivatives : array of shape (m, N, d) or (m, d)
        ``y', y'', ...`` of the scaled flow, at least as many as the bounds read.
    max_speed, max_acceleration, max_jerk : float > 0, inf or None
    """
    v, a, j = _limits(max_speed, max_acceleration, max_jerk)
    y = as_array(flow_derivatives, "flow_derivatives")
    needed = flow_orders_needed(1, a, j)
    if y.ndim not in (2, 3) or y.shape[0] < needed:
        raise ValueError(f"flow_derivatives must have shape (m, N, d) or (m, d) with m >= "
                         f"{needed}, got {y.shape}")
    return _bounded_sigma(y, 0, v, a, j)[0]


def _limits(max_speed, max_acceleration, max_jerk) -> tuple[float, float, float]:
    return (
        check_max_speed(max_speed),
        check_limit(max_acceleration, "max_acceleration"),
        check_limit(max_jerk, "max_jerk"),
    )


def bounded_time_scaled_derivatives(
    flow_derivatives, order: int, max_speed=None, max_acceleration=None, max_jerk=None
) -> np.ndarray:
    """Derivatives of ``g = sigma F`` along its own flow, sigma of :func:`bounded_factor`.

    The time scaling of :func:`time_scaled_derivatives` with the factor that bounds the
    speed, the acceleration and the jerk of the *frozen* scaling (sigma held constant:
    ``sigma |y'|``, ``sigma^2 |y''|``, ``sigma^3 |y'''|``).  The returned orders are the
    exact time derivatives of the bounded flow (sigma's own derivatives along the flow
    included), which are bounded only where sigma varies slowly along the flow;
    docs/design/speed-limit.md gives the terms and the measurements.

    Parameters
    ----------
    flow_derivatives : array of shape (m, N, d) or (m, d)
        ``y', .., y^(m)`` of the scaled flow, ``m >= flow_orders_needed(order, ..)``
        (:func:`flow_derivatives` gives them beyond order 4).
    order : int
        Orders returned, 1 (velocity) to 4 (snap).
    max_speed, max_acceleration, max_jerk : float > 0, inf or None
        m/s, m/s^2, m/s^3; with the acceleration and jerk bounds None or inf this is
        :func:`time_scaled_derivatives` on the first ``order`` orders.

    Returns
    -------
    array of shape (order, N, d) or (order, d)
    """
    v, a, j = _limits(max_speed, max_acceleration, max_jerk)
    y = as_array(flow_derivatives, "flow_derivatives")
    if not isinstance(order, int | np.integer) or not 1 <= order <= 4:
        raise ValueError(f"order must be an integer 1..4, got {order!r}")
    needed = flow_orders_needed(order, a, j)
    if y.ndim not in (2, 3) or y.shape[0] < needed:
        raise ValueError(
            f"flow_derivatives must have shape (m, N, d) or (m, d) with m >= {needed} "
            f"for order {order} and these bounds, got {y.shape}"
        )
    if math.isinf(a) and math.isinf(j):
        return time_scaled_derivatives(y[:order], v)
    return _compose(y, _bounded_sigma(y, order - 1, v, a, j), order)


def bounded_derivatives(
    model: SEDS,
    x,
    order: int = 3,
    scale: float = 1.0,
    max_speed=None,
    max_acceleration=None,
    max_jerk=None,
) -> np.ndarray:
    """Velocity .. snap of the bounded flow ``xi_dot = sigma(xi) s f(xi)`` at points x.

    See :func:`bounded_time_scaled_derivatives`; without acceleration and jerk bounds this
    is :func:`speed_limited_derivatives`.  One point (d,) runs on the compiled kernel
    :func:`seds_drake.kernels.speed_limit.bounded_point_derivatives`.

    Returns
    -------
    array of shape (order, N, d), or (order, d) for a single point
    """
    v, a, j = _limits(max_speed, max_acceleration, max_jerk)
    if math.isinf(a) and math.isinf(j):
        return speed_limited_derivatives(model, x, order, scale, v)
    model.derivatives(x, order, scale)  # validates x, order and scale
    m = flow_orders_needed(order, a, j)
    x = np.asarray(x, dtype=float)
    if x.ndim == 1:
        out = np.empty((order, x.shape[0]))
        _kernel.bounded_point_derivatives(
            np.ascontiguousarray(x), order, float(scale), v, a, j, *model.kernel_arrays(), out
        )
        return out
    flow = flow_derivatives(model, x, m, float(scale))
    return _compose(flow, _bounded_sigma(flow, order - 1, v, a, j), order)


def derivative_peaks(
    model: SEDS,
    x,
    scale: float = 1.0,
    max_speed=None,
    max_acceleration=None,
    max_jerk=None,
    batch: int = 20_000,
) -> dict:
    """The certificate over sample points: the largest |speed|, |acceleration|, |jerk|.

    Returns the maxima over ``x`` (N, d) of the bounded flow's exact ``|xi'|``,
    ``|xi''|``, ``|xi'''|`` (keys ``speed_m_s``, ``acceleration_m_s2``, ``jerk_m_s3``)
    and of its frozen terms ``sigma^2 |y''|``, ``sigma^3 |y'''|``
    (``frozen_acceleration_m_s2``, ``frozen_jerk_m_s3``), which the construction bounds.
    """
    v, a, j = _limits(max_speed, max_acceleration, max_jerk)
    x = as_array(x, "x")
    if x.ndim != 2:
        raise ValueError(f"x must have shape (N, d), got {x.shape}")
    model.derivatives(x[:1], 3, scale)
    peaks = np.zeros(5)
    for start in range(0, x.shape[0], batch):
        flow = flow_derivatives(model, x[start : start + batch], flow_orders_needed(3, a, j), scale)
        sigma = _bounded_sigma(flow, 2, v, a, j) if np.isfinite([a, j]).any() else None
        out = (
            _compose(flow, sigma, 3)
            if sigma is not None
            else time_scaled_derivatives(flow[:3], v)
        )
        s0 = sigma[0] if sigma is not None else speed_factor(np.linalg.norm(flow[0], axis=-1), v)
        norms = np.linalg.norm(out, axis=-1).max(axis=-1)
        frozen = [
            (s0**2 * np.linalg.norm(flow[1], axis=-1)).max(),
            (s0**3 * np.linalg.norm(flow[2], axis=-1)).max(),
        ]
        peaks = np.maximum(peaks, np.concatenate([norms, frozen]))
    keys = ("speed_m_s", "acceleration_m_s2", "jerk_m_s3", "frozen_acceleration_m_s2",
            "frozen_jerk_m_s3")
    return {key: float(value) for key, value in zip(keys, peaks, strict=True)}
