"""SEDS: a GMM-based first-order dynamical system with exact time derivatives along its flow.

The model is Gaussian mixture regression (4.3) rewritten as a mixture of
linear systems (4.4)-(4.5),

    xi_dot = f(xi) = sum_k h_k(xi) (A_k xi + b_k),

in coordinates ``xi = x - x*`` of the joint GMM on ``(xi, xi_dot)``.  Besides
the velocity, :meth:`SEDS.derivatives` returns the acceleration (4.21)-(4.24),
jerk (4.25)-(4.27) and snap (4.32) of the flow, all exact.  The thesis left
the third derivative of ``h_k`` in the snap to numerics; here it is closed
analytically by differentiating the log-weights along the flow:

- ``l_k = log(pi_k N(xi | mu_k, Sigma_k))`` is quadratic in ``xi``, so its
  n-th time derivative along any curve is the finite sum
  ``l_k^(n) = -(xi - mu_k)^T P_k xi^(n) - 1/2 sum_{j=1}^{n-1} C(n, j) xi^(j)^T P_k xi^(n-j)``
  with ``P_k = Sigma_k^-1`` (no tensor is ever built: every term is a
  bilinear form in vectors of the flow);
- ``h = softmax(l)``, so with ``u_k = log h_k = l_k - L`` and ``L`` the
  log-sum-exp, ``h_k^(n) = sum_{j<n} C(n-1, j) h_k^(j) u_k^(n-j)`` and
  ``L^(n) = sum_k sum_{j<n} C(n-1, j) h_k^(j) l_k^(n-j)``;
- Leibniz's rule on ``h_k (A_k xi + b_k)`` then gives
  ``xi^(n+1) = s [Abar_n xi + bbar_n + sum_{j<n} C(n, j) Abar_j xi^(n-j)]`` with
  ``Abar_j = sum_k h_k^(j) A_k`` and ``bbar_j = sum_k h_k^(j) b_k``.

For n = 1, 2 these are (4.21)-(4.24) and (4.25)-(4.27) regrouped; for n = 3
they are (4.32) with ``d^3 h_k / d xi^3`` contracted with the flow's vectors.
A constant speed factor ``s`` (the DS is ``s f``) enters the chain through
``xi_dot = s f``, so the n-th derivative scales by ``s**n`` without being
multiplied in afterwards.

Numerics: the weights are computed in the log domain (log-sum-exp), so a
point far from every Gaussian gets finite, correct outputs instead of 0/0;
the time derivatives of the log-weights are shifted by those of the dominant
Gaussian before centring, which removes the cancellation that would
otherwise grow with the distance.  Only where float64 itself overflows (the
log-weights of a point far beyond the data, or derivative terms at a huge
scale) is a result not finite; then a ``ValueError`` names the point instead
of returning NaN.  The derivatives run in the compiled kernels of
:mod:`seds_drake.kernels.seds` (one point, or the rows of an array); the
weights, log-density and velocity of many points are matrix products
against matrices precomputed once per model.
"""

from __future__ import annotations

import inspect
import math
import os
from dataclasses import MISSING, fields
from math import comb
from typing import Any, NamedTuple

import numpy as np
from sklearn.base import BaseEstimator

from seds_drake.core.validation import (
    as_array,
    as_covariances,
    as_int,
    as_points,
    as_priors,
    as_scale,
    as_vector,
    require_finite,
    require_fitted,
)
from seds_drake.ds.random_gmm import random_stable_gmm
from seds_drake.ds.seds_file import read_seds_file, write_seds_file
from seds_drake.ds.seds_stability import (
    StabilityReport,
    attractor_residual,
    stability_failure,
    stability_margin,
)
from seds_drake.kernels.seds import batch_derivatives, point_derivatives
from seds_drake.training.fit import FitSettings, as_temperature, fit_seds

__all__ = ["SEDS", "StabilityReport", "random_stable_seds"]

_MAX_ORDER = 4
_HOW_TO_FIT = "fit, from_gmm or load"
#: The hyperparameters of SEDS and their defaults: the fields of FitSettings.
_HYPERPARAMETERS = {
    f.name: (None if f.default is MISSING else f.default) for f in fields(FitSettings)
}


class SedsKernelArrays(NamedTuple):
    """What the compiled SEDS kernels (:mod:`seds_drake.kernels.seds`) take, contiguous float64.

    Attributes
    ----------
    means : array of shape (K, d)
        The Gaussians' position means mu_k.
    precisions : array of shape (K, d, d)
        Their position precisions Sigma_k^-1.
    A : array of shape (K, d, d)
    b : array of shape (K, d)
        The local linear systems.
    log_norm : array of shape (K,)
        ``log pi_k - (d log(2 pi) + log det Sigma_k) / 2``.
    binom : array of shape (5, 5)
        Binomial coefficients C(k, m) of the derivative recursion.
    """

    means: np.ndarray
    precisions: np.ndarray
    A: np.ndarray
    b: np.ndarray
    log_norm: np.ndarray
    binom: np.ndarray


class SEDS(BaseEstimator):
    """Stable Estimator of Dynamical Systems, a scikit-learn estimator.

    ``__init__`` stores the training hyperparameters only; a model is set by
    :meth:`fit` (constrained training, :mod:`seds_drake.training`), by
    :meth:`from_gmm` (a joint GMM on ``(xi, xi_dot)``) or by :meth:`load`.

    Parameters
    ----------
    n_components : int
        Number of Gaussians K (the one positional hyperparameter).
    **hyperparameters
        The other fields of :class:`~seds_drake.training.fit.FitSettings`
        by name, with its defaults (``eigenvalue_bounds`` in data units
        squared).  FitSettings documents and validates each; here they are stored as
        given (scikit-learn's rule), and :attr:`fit_settings` validates
        them.  ``get_params``, ``set_params`` and ``sklearn.base.clone``
        work as for any scikit-learn estimator.

    Attributes
    ----------
    priors_ : array of shape (K,)
    means_ : array of shape (K, 2d)
        Joint means ``(mu_xi, mu_xi_dot)``.
    covariances_ : array of shape (K, 2d, 2d)
        Joint covariances (4.2).
    A_ : array of shape (K, d, d)
        ``A_k = Sigma_xi_dot,xi Sigma_xi,xi^-1`` (4.5).
    b_ : array of shape (K, d)
        ``b_k = mu_xi_dot - A_k mu_xi`` (4.5).
    attractor_ : array of shape (d,)
        The attractor ``xi*`` in model coordinates (usually zeros).
    n_features_in_ : int
        The dimension d.
    n_components_ : int
        The number of Gaussians of the model (the hyperparameter
        ``n_components`` stays as it was given).
    fit_info_ : TrainingInfo
        How the training went (only after :meth:`fit`, or loaded from a
        file): :class:`~seds_drake.training.info.TrainingInfo`, among it the
        ``solver`` that trained the model, how it ended (``status``,
        ``converged``), the ``kkt_error`` reached, ``iterations`` and every
        restart (``restarts``).
    """

    def __init__(self, n_components: int = 5, **hyperparameters: Any) -> None:
        # The signature scikit-learn reads is built from FitSettings below.
        unknown = sorted(set(hyperparameters) - set(_HYPERPARAMETERS))
        if unknown:
            raise TypeError(f"unknown SEDS hyperparameter(s) {unknown}; the hyperparameters "
                            "are the fields of FitSettings")
        self.n_components = n_components
        for name, default in _HYPERPARAMETERS.items():
            if name != "n_components":
                setattr(self, name, hyperparameters.get(name, default))

    @property
    def fit_settings(self) -> FitSettings:
        """The hyperparameters as one validated :class:`FitSettings` (``ValueError`` if invalid)."""
        return FitSettings(**self.get_params())

    def __repr__(self) -> str:
        fitted = (f", fitted K={self.n_components_}, d={self.n_features_in_}"
                  if self._is_set() else "")
        units = getattr(self, "units_", None)
        fitted += f", units={units}" if units is not None else ""
        return f"SEDS(n_components={self.n_components}{fitted})"

    # ------------------------------------------------------------------ set-up

    def fit(self, x, x_dot) -> SEDS:
        """Train the model on demonstrations (4.17) and return self.

        The hyperparameters go to :func:`seds_drake.training.fit_seds` as
        one :class:`FitSettings` (:attr:`fit_settings`), which validates them.

        Parameters
        ----------
        x : array of shape (N, d)
            Positions in attractor-centred coordinates ``xi = x - x*``.
        x_dot : array of shape (N, d)
            Velocities.

        Returns
        -------
        self
        """
        result = fit_seds(x, x_dot, settings=self.fit_settings)
        self._set_gmm(result.priors, result.means, result.covariances, None)
        self.fit_info_ = result.info
        return self

    @classmethod
    def from_gmm(cls, priors, means, covariances, attractor=None, **params: Any) -> SEDS:
        """Build a model from a joint GMM on ``(xi, xi_dot)``, (4.1)-(4.5).

        Parameters
        ----------
        priors : array of shape (K,)
            Positive, summing to 1.
        means : array of shape (K, 2d)
            Joint means ``(mu_xi, mu_xi_dot)``.
        covariances : array of shape (K, 2d, 2d)
            Symmetric positive definite joint covariances.
        attractor : array of shape (d,), optional
            The attractor ``xi*`` in these coordinates (default zeros).
        **params
            Hyperparameters stored on the model (see :class:`SEDS`);
            ``n_components`` defaults to the number of Gaussians given.

        Raises
        ------
        ValueError
            For wrong shapes, non-finite numbers, priors that are not a
            distribution or covariances that are not symmetric positive
            definite.
        """
        model = cls(**{"n_components": int(np.shape(priors)[0]), **params})
        model._set_gmm(priors, means, covariances, attractor)
        return model

    def _is_set(self) -> bool:
        return hasattr(self, "A_")

    def _set_gmm(self, priors, means, covariances, attractor) -> None:
        priors = as_priors(priors, "priors").copy()
        K = priors.shape[0]
        means = as_array(means, "means", (K, None)).copy()
        D = means.shape[1]
        if D == 0 or D % 2:
            raise ValueError(f"means must have an even number 2d > 0 of columns, got {D}")
        d = D // 2
        covariances = as_covariances(covariances, "covariances", (K, D, D))
        attractor = np.zeros(d) if attractor is None else as_vector(attractor, d, "attractor")
        attractor = attractor.copy()

        s_xx = covariances[:, :d, :d]
        s_vx = covariances[:, d:, :d]
        mu_x = means[:, :d]
        mu_v = means[:, d:]
        chol = np.linalg.cholesky(s_xx)
        eye = np.broadcast_to(np.eye(d), (K, d, d))
        chol_inv = np.linalg.solve(chol, eye)
        prec = chol_inv.transpose(0, 2, 1) @ chol_inv
        prec = 0.5 * (prec + prec.transpose(0, 2, 1))
        # A_k = Sigma_vx Sigma_xx^-1, via the Cholesky factor for accuracy.
        A = np.linalg.solve(s_xx, s_vx.transpose(0, 2, 1)).transpose(0, 2, 1)
        b = mu_v - np.einsum("kij,kj->ki", A, mu_x)

        self.priors_ = priors
        self.means_ = means
        self.covariances_ = covariances
        self.attractor_ = attractor
        self.A_ = A
        self.b_ = b
        self.n_features_in_ = d
        self.n_components_ = K
        self._precompute(mu_x, chol, prec)

    def _precompute(self, mu_x: np.ndarray, chol: np.ndarray, prec: np.ndarray) -> None:
        K, d = mu_x.shape
        self._chol_xx = chol
        self._prec_xx = prec
        log_det = 2.0 * np.log(np.diagonal(chol, axis1=1, axis2=2)).sum(axis=1)
        self._log_norm = np.log(self.priors_) - 0.5 * (d * np.log(2.0 * np.pi) + log_det)
        self._mu_xx = mu_x
        self._apply_temperature()

    def _apply_temperature(self) -> None:
        """The gating arrays for the temperature beta: ``h_k ~ (pi_k N_k)^beta``.

        ``beta log(pi_k N_k)`` is the log-weight of a mixture with the precisions and the log
        normalisers times beta, so every evaluation (and the kernels) reads tempered arrays;
        beta = 1 leaves them as they are, bit for bit.
        """
        beta = as_temperature(self.temperature)
        self._beta = beta
        mu_x, K, d = self._mu_xx, *self._mu_xx.shape
        prec = self._prec_xx if beta == 1.0 else beta * self._prec_xx
        log_norm = self._log_norm if beta == 1.0 else beta * self._log_norm
        p_mu = np.einsum("kij,kj->ki", prec, mu_x)
        mu_p_mu = np.einsum("ki,ki->k", mu_x, p_mu)
        # log-weights l_k(xi) = phi(xi) @ W_l with phi = (1, xi, xi_i xi_j for i <= j):
        # one matrix product for all Gaussians, off-diagonal terms counted twice.
        self._tri = np.triu_indices(d)
        tri_weight = np.where(self._tri[0] == self._tri[1], 1.0, 2.0)
        self._w_log = np.vstack(
            [
                (log_norm - 0.5 * mu_p_mu)[None, :],
                p_mu.T,
                -0.5 * (prec[:, self._tri[0], self._tri[1]] * tri_weight).T,
            ]
        )
        # mixtures sum_k w_k (A_k, b_k) for any weights w, and with a column of
        # ones the normaliser sum_k w_k: w @ W_ab1.
        self._w_ab1 = np.hstack([self.A_.reshape(K, d * d), self.b_, np.ones((K, 1))])
        self._kernel_args = (
            np.ascontiguousarray(mu_x),
            np.ascontiguousarray(prec),
            np.ascontiguousarray(self.A_),
            np.ascontiguousarray(self.b_),
            np.ascontiguousarray(log_norm),
            _BINOM,
        )

    def kernel_arrays(self) -> SedsKernelArrays:
        """The fitted model's arrays as the compiled kernels take them (a SedsKernelArrays)."""
        require_fitted(self, "A_", _HOW_TO_FIT)
        if self.temperature != self._beta:
            self._apply_temperature()
        return SedsKernelArrays(*self._kernel_args)

    # ------------------------------------------------------------- evaluation

    def _points(self, x) -> tuple[np.ndarray, bool]:
        """``x`` checked as one point (d,) or rows (N, d) of model coordinates; single flag."""
        try:
            d = self.n_features_in_
        except AttributeError:
            require_fitted(self, "A_", _HOW_TO_FIT)
            raise
        if self.temperature != self._beta:  # set_params after the fit
            self._apply_temperature()
        return as_points(x, "x", d)

    def _finite_result(self, out: np.ndarray, x: np.ndarray, single: bool, what: str):
        """``out`` if finite; otherwise a ValueError naming the points of ``x`` it fails at.

        Only a point too far from every Gaussian (or a huge scale) overflows.
        """
        try:
            return require_finite(out, what)
        except ValueError:
            pass
        if single:
            where = f"x = {_text(x)} (|x| = {np.linalg.norm(x):.3g})"
        else:
            bad = ~np.isfinite(out)
            bad = bad.any(axis=(0, 2)) if bad.ndim == 3 else bad.reshape(len(x), -1).any(axis=1)
            rows = np.flatnonzero(bad)
            first = x[rows[0]]
            where = (
                f"rows {rows[:10].tolist()} of x (first x = {_text(first)}, "
                f"|x| = {np.linalg.norm(first):.3g})"
            )
        raise ValueError(
            f"SEDS.{what}: the result at {where} is not finite: the point is too far from the "
            "model's Gaussians (or the scale too large) for float64, whose range the "
            "log-weights or the derivative terms exceed"
        )

    def weights(self, x) -> np.ndarray:
        """Activations h_k(xi) (4.5), computed by log-sum-exp.

        Parameters
        ----------
        x : array of shape (N, d) or (d,)

        Returns
        -------
        h : array of shape (N, K) or (K,)
        """
        x, single = self._points(x)
        X = x[None, :] if single else x
        h = self._finite_result(self._weights(X), x, single, "weights")
        return h[0] if single else h

    def log_density(self, x) -> np.ndarray:
        """``log sum_k pi_k N(xi | mu_k, Sigma_k)`` of the position marginal.

        Parameters
        ----------
        x : array of shape (N, d) or (d,)

        Returns
        -------
        array of shape (N,) or scalar array
        """
        x, single = self._points(x)
        X = x[None, :] if single else x
        l = self._log_weights(X)
        if self._beta != 1.0:  # the tempered log-weights are beta times the density's
            l = l / self._beta
        m = l.max(axis=1)
        out = m + np.log(np.exp(l - m[:, None]).sum(axis=1))
        out = self._finite_result(out, x, single, "log_density")
        return out[0] if single else out

    def _log_weights(self, X: np.ndarray) -> np.ndarray:
        N, d = X.shape
        phi = np.empty((N, 1 + d + len(self._tri[0])))
        phi[:, 0] = 1.0
        phi[:, 1 : 1 + d] = X
        np.multiply(X[:, self._tri[0]], X[:, self._tri[1]], out=phi[:, 1 + d :])
        return phi @ self._w_log

    def _weights(self, X: np.ndarray) -> np.ndarray:
        l = self._log_weights(X)
        w = np.exp(l - l.max(axis=1, keepdims=True))
        w /= w.sum(axis=1, keepdims=True)
        return w

    def predict(self, x, scale: float = 1.0) -> np.ndarray:
        """Velocity of the DS, (4.3)-(4.5).

        Parameters
        ----------
        x : array of shape (N, d) or (d,)
            Positions in model coordinates ``xi``.
        scale : float
            Constant speed factor s; returns ``s f(xi)``.

        Returns
        -------
        xi_dot : array of the shape of ``x``
        """
        x, single = self._points(x)
        scale = as_scale(scale)
        if single:
            out = self._single(x, 1, scale)
            if math.isfinite(sum(out[0].tolist())):
                return out[0]
            return self._finite_result(out, x, True, "predict")[0]
        N, d = x.shape
        dd = d * d
        # unnormalised weights; the normaliser comes out of the same product (last column)
        w = self._log_weights(x)
        w -= w.max(axis=1, keepdims=True)
        np.exp(w, out=w)
        m = w @ self._w_ab1
        m[:, :-1] /= m[:, -1:]
        v = np.einsum("nij,nj->ni", m[:, :dd].reshape(N, d, d), x) + m[:, dd:-1]
        if scale != 1.0:
            v *= scale
        return self._finite_result(v, x, False, "predict")

    def derivatives(self, x, order: int = 3, scale: float = 1.0) -> np.ndarray:
        """Velocity and its exact time derivatives along the flow.

        Velocity (4.4), acceleration (4.21)-(4.24), jerk (4.25)-(4.27) and
        snap (4.32) with the third derivative of h_k taken analytically
        (see the module docstring for the recursion used).

        Parameters
        ----------
        x : array of shape (N, d) or (d,)
            Positions in model coordinates ``xi``.
        order : int
            Number of derivatives, 1 (velocity) to 4 (up to snap).
        scale : float
            Constant speed factor s of the DS ``s f``; the n-th derivative
            scales as ``s**n``.

        Returns
        -------
        array of shape (order, N, d), or (order, d) for a single point
            ``out[n - 1]`` is the n-th time derivative of xi.
        """
        x, single = self._points(x)
        order = as_int(order, "order", minimum=1, maximum=_MAX_ORDER)
        scale = as_scale(scale)
        if single:
            out = self._single(x, order, scale)
            # A NaN or inf anywhere in the recursion reaches its last order: checking that
            # row (a few floats) is as good as checking them all.
            if math.isfinite(sum(out[-1].tolist())):
                return out
        else:
            rows = np.empty((x.shape[0], order, x.shape[1]))
            batch_derivatives(np.ascontiguousarray(x), order, scale, *self._kernel_args, rows)
            out = np.ascontiguousarray(rows.transpose(1, 0, 2))
        return self._finite_result(out, x, single, "derivatives")

    def _single(self, x: np.ndarray, order: int, s: float) -> np.ndarray:
        out = np.empty((order, x.shape[0]))
        point_derivatives(x, order, s, *self._kernel_args, out)
        return out

    # -------------------------------------------------------------- stability

    def stability(self) -> StabilityReport:
        """Both stability conditions (4.6) as numbers; see :class:`StabilityReport`."""
        return StabilityReport(self.stability_margin(), self.attractor_residual())

    def stability_margin(self) -> float:
        """``max_k lambda_max(A_k + A_k^T)``; negative means (4.6b) holds for every k."""
        require_fitted(self, "A_", _HOW_TO_FIT)
        return stability_margin(self.A_)

    def attractor_residual(self) -> float:
        """``max_k ||b_k + A_k xi*||_inf``: how far condition (4.6a) is from holding."""
        require_fitted(self, "A_", _HOW_TO_FIT)
        return attractor_residual(self.A_, self.b_, self.attractor_)

    def is_stable(self, atol: float = 1e-9) -> bool:
        """True when (4.6b) holds strictly and (4.6a) to ``atol`` relative to the velocity scale."""
        return self._stability_failure(atol) is None

    def require_stable(self, atol: float = 1e-9) -> SEDS:
        """``self`` if :meth:`is_stable`; otherwise ValueError naming the failed condition.

        The message names the Gaussian whose ``A_k + A_k^T`` has the largest
        eigenvalue >= 0 (4.6b), or the one with the largest attractor
        residual ``||b_k + A_k xi*||_inf`` (4.6a) above ``atol`` times the
        velocity scale.  Used by :func:`seds_drake.core.validation.require_stable_model`.
        """
        failure = self._stability_failure(atol)
        if failure is not None:
            raise ValueError(f"SEDS model is not stable: {failure}")
        return self

    def _stability_failure(self, atol: float) -> str | None:
        require_fitted(self, "A_", _HOW_TO_FIT)
        velocity_scale = float(np.abs(self.means_[:, self.n_features_in_ :]).max())
        return stability_failure(self.A_, self.b_, self.attractor_, velocity_scale, atol)

    # --------------------------------------------------------------- file I/O

    def save(self, path: str | os.PathLike) -> os.PathLike:
        """Write the model to an ``.npz`` model file (the format of
        :mod:`seds_drake.ds.seds_file`, kind "SEDS", version 2); returns the path written."""
        require_fitted(self, "A_", _HOW_TO_FIT)
        return write_seds_file(self, path)

    @classmethod
    def load(cls, path: str | os.PathLike) -> SEDS:
        """Read a model written by :meth:`save`, validating everything.

        Raises
        ------
        FileNotFoundError
            If there is no file.
        ValueError
            Naming the file and the problem: not a model file, another kind
            or version, corrupted or pickled content, wrong shapes, NaN or
            complex entries, priors that are not a distribution, covariances
            that are not SPD, invalid hyperparameters, a model that fails
            its stability conditions (4.6) (:meth:`require_stable`), or one
            whose parameters or flow over its data region are not finite and
            bounded (:func:`~seds_drake.core.validation.require_bounded_flow`).
        """
        return read_seds_file(cls, path)


# The binomial coefficients C(n, j) of the derivative recursion (the kernel's too).
_BINOM = np.array(
    [[comb(n, j) for j in range(_MAX_ORDER + 1)] for n in range(_MAX_ORDER + 1)], float
)


SEDS.__init__.__signature__ = inspect.Signature([
    inspect.Parameter("self", inspect.Parameter.POSITIONAL_OR_KEYWORD),
    inspect.Parameter("n_components", inspect.Parameter.POSITIONAL_OR_KEYWORD,
                      default=_HYPERPARAMETERS["n_components"]),
    *(inspect.Parameter(name, inspect.Parameter.KEYWORD_ONLY, default=default)
      for name, default in _HYPERPARAMETERS.items() if name != "n_components"),
])


def _text(x: np.ndarray) -> str:
    return "[" + ", ".join(f"{v:.3g}" for v in x.tolist()) + "]"


def random_stable_seds(
    n_components: int,
    dim: int,
    rng: np.random.Generator | int | None = None,
    *,
    extent: float = 1.0,
    attractor=None,
    width: tuple[float, float] = (0.1, 0.4),
    contraction: tuple[float, float] = (0.5, 2.0),
    rotation: float = 1.0,
) -> SEDS:
    """A random SEDS model that satisfies the stability conditions (4.6).

    The joint GMM of :func:`seds_drake.ds.random_gmm.random_stable_gmm` (same
    arguments, which its docstring explains) through :meth:`SEDS.from_gmm`.
    """
    priors, means, covariances, xs = random_stable_gmm(
        n_components, dim, rng, extent=extent, attractor=attractor, width=width,
        contraction=contraction, rotation=rotation,
    )  # fmt: skip
    return SEDS.from_gmm(priors, means, covariances, attractor=xs)
