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
log-weights of a point some 1e154 away, or derivative terms at a huge scale)
is a result not finite; then a ``ValueError`` names the point instead of
returning NaN.  All per-component work is a matrix
product against matrices precomputed once per model (inverses, Cholesky
log-determinants, stacked ``A_k``/``b_k``), so there is no Python loop over
samples or components.
"""

from __future__ import annotations

import math
import os
from math import comb
from typing import Any, NamedTuple

import numpy as np

from seds_drake.core.model_io import load_model, require_array, save_model
from seds_drake.core.validation import (
    as_array,
    as_covariances,
    as_int,
    as_points,
    as_positive,
    as_priors,
    as_scale,
    as_vector,
    require_finite,
    require_fitted,
)
from seds_drake.kernels import COMPILED
from seds_drake.kernels.seds import point_derivatives

__all__ = ["SEDS", "StabilityReport", "random_stable_seds"]

_KIND = "SEDS"
_VERSION = 1
_MAX_ORDER = 4
_HOW_TO_FIT = "fit, from_gmm or load"


class StabilityReport(NamedTuple):
    """Stability conditions (4.6) of a SEDS model.

    Attributes
    ----------
    margin : float
        ``max_k lambda_max(A_k + A_k^T)``; negative means (4.6b) holds.
    attractor_residual : float
        ``max_k ||b_k + A_k xi*||_inf``; zero (to rounding) means (4.6a) holds.
    """

    margin: float
    attractor_residual: float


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


class SEDS:
    """Stable Estimator of Dynamical Systems, scikit-learn style.

    ``__init__`` stores the training hyperparameters only; a model is set by
    :meth:`fit` (constrained training, :mod:`seds_drake.training`), by
    :meth:`from_gmm` (a joint GMM on ``(xi, xi_dot)``) or by :meth:`load`.

    Parameters
    ----------
    n_components : int
        Number of Gaussians K.
    objective : {"likelihood", "mse"}
        Training cost (4.17a) (default) or the mean square velocity error.
        From the re-fitted feasible start the likelihood gives usable models
        at every K measured (synthetic set, K = 5..35: training velocity
        MSE 0.0013-0.006 m^2/s^2, largest error 0.27 m/s; README Training);
        "mse" fits the velocities about 3 times closer at K = 10.
    eigenvalue_bounds : (float, float) or None
        ``(alpha, beta)``, finite with 0 < alpha < beta: bounds on the
        eigenvalues of each position covariance (4.33)-(4.37), in data units
        squared; None for no bounds.  The thesis's pair, beta = 100 alpha, is
        ``EigenvalueBounds.from_alpha(alpha).as_tuple()``
        (:mod:`seds_drake.training.bounds`).  :meth:`fit` also accepts an
        ``EigenvalueBounds``, but only a pair is stored by :meth:`save`.
    solver : str or None
        Training solver: "em" (the constrained EM of
        :mod:`seds_drake.training.em`), "ipopt", "snopt" or "nlopt" (the
        program as a Drake MathematicalProgram); None for the default of
        the objective (:func:`seds_drake.training.fit_seds`: "em" for the
        likelihood, "ipopt" for "mse").
    n_restarts : int
        Number of training runs from different initial GMMs.
    max_iterations : int
        Iteration limit of the solver.
    tol : float or None
        Convergence tolerance of the solver; None for its default
        (:func:`seds_drake.training.fit_seds`).
    random_state : int
        Seed of the initialisation.
    n_jobs : int
        Parallel training runs.
    verbose : bool
        Print solver progress.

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
    fit_info_ : dict
        Training information (only after :meth:`fit`, or loaded from a
        file): :attr:`seds_drake.training.TrainingResult.info`, among it how
        the training ended (``status``: "solved" when the solver's
        convergence test was met, else "iteration limit" or "failed";
        ``converged``), the ``kkt_error`` reached, ``iterations`` and the
        per-restart details (``restarts``).
    """

    def __init__(
        self,
        n_components: int = 5,
        *,
        objective: str = "likelihood",
        eigenvalue_bounds: tuple[float, float] | None = None,
        solver: str | None = None,
        n_restarts: int = 1,
        max_iterations: int = 1000,
        tol: float | None = None,
        random_state: int = 0,
        n_jobs: int = 1,
        verbose: bool = False,
    ) -> None:
        self.n_components = n_components
        self.objective = objective
        self.eigenvalue_bounds = eigenvalue_bounds
        self.solver = solver
        self.n_restarts = n_restarts
        self.max_iterations = max_iterations
        self.tol = tol
        self.random_state = random_state
        self.n_jobs = n_jobs
        self.verbose = verbose

    _PARAM_NAMES = (
        "n_components",
        "objective",
        "eigenvalue_bounds",
        "solver",
        "n_restarts",
        "max_iterations",
        "tol",
        "random_state",
        "n_jobs",
        "verbose",
    )

    def get_params(self, deep: bool = True) -> dict[str, Any]:
        """The hyperparameters given to ``__init__``, as a dict."""
        return {name: getattr(self, name) for name in self._PARAM_NAMES}

    def set_params(self, **params: Any) -> SEDS:
        """Set hyperparameters by name; returns self."""
        for name, value in params.items():
            if name not in self._PARAM_NAMES:
                raise ValueError(f"unknown SEDS hyperparameter {name!r}")
            setattr(self, name, value)
        return self

    def __repr__(self) -> str:
        fitted = f", fitted d={self.n_features_in_}" if self._is_set() else ""
        return f"SEDS(n_components={self.n_components}{fitted})"

    # ------------------------------------------------------------------ set-up

    def fit(self, x, x_dot) -> SEDS:
        """Train the model on demonstrations (4.17) and return self.

        The hyperparameters go unchanged to
        :func:`seds_drake.training.fit_seds`, which validates them.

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
        try:
            from seds_drake.training import fit_seds
        except ImportError as err:
            raise ImportError(
                "SEDS.fit needs seds_drake.training.fit_seds, which is not available "
                f"in this installation ({err})"
            ) from err
        result = fit_seds(x, x_dot, **self.get_params())
        self._set_gmm(result.priors, result.means, result.covariances, None)
        self.fit_info_ = dict(result.info)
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
            Hyperparameters stored on the model (see :class:`SEDS`).

        Raises
        ------
        ValueError
            For wrong shapes, non-finite numbers, priors that are not a
            distribution or covariances that are not symmetric positive
            definite.
        """
        model = cls(**params) if params else cls(n_components=int(np.shape(priors)[0]))
        if params:
            model.n_components = int(np.shape(priors)[0])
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
        self.n_components = K
        self._precompute(mu_x, chol, prec)

    def _precompute(self, mu_x: np.ndarray, chol: np.ndarray, prec: np.ndarray) -> None:
        K, d = mu_x.shape
        self._chol_xx = chol
        self._prec_xx = prec
        log_det = 2.0 * np.log(np.diagonal(chol, axis1=1, axis2=2)).sum(axis=1)
        self._log_norm = np.log(self.priors_) - 0.5 * (d * np.log(2.0 * np.pi) + log_det)
        p_mu = np.einsum("kij,kj->ki", prec, mu_x)
        mu_p_mu = np.einsum("ki,ki->k", mu_x, p_mu)
        # log-weights l_k(xi) = phi(xi) @ W_l with phi = (1, xi, xi_i xi_j for i <= j):
        # one matrix product for all Gaussians, off-diagonal terms counted twice.
        self._tri = np.triu_indices(d)
        tri_weight = np.where(self._tri[0] == self._tri[1], 1.0, 2.0)
        self._w_log = np.vstack(
            [
                (self._log_norm - 0.5 * mu_p_mu)[None, :],
                p_mu.T,
                -0.5 * (prec[:, self._tri[0], self._tri[1]] * tri_weight).T,
            ]
        )
        # time derivatives of l_k: (vec(F), w) @ W_d = -vec(F) . vec(P_k) + w . P_k mu_k.
        self._w_dlog = np.vstack([-prec.reshape(K, d * d).T, p_mu.T])
        # mixtures sum_k c_k (A_k, b_k) for any weights c: c @ W_ab.
        self._w_ab = np.hstack([self.A_.reshape(K, d * d), self.b_])
        # with a column of ones the same product also gives the normaliser sum_k w_k.
        self._w_ab1 = np.hstack([self._w_ab, np.ones((K, 1))])
        # the single-point path works on the same matrices, transposed contiguous.
        self._w_log_t = np.ascontiguousarray(self._w_log.T)
        self._w_dlog_t = np.ascontiguousarray(self._w_dlog.T)
        self._w_ab_t = np.ascontiguousarray(self._w_ab.T)
        self._kernel_args = (
            np.ascontiguousarray(mu_x),
            np.ascontiguousarray(prec),
            np.ascontiguousarray(self.A_),
            np.ascontiguousarray(self.b_),
            np.ascontiguousarray(self._log_norm),
            _BINOM,
        )

    def kernel_arrays(self) -> SedsKernelArrays:
        """The fitted model's arrays as the compiled kernels take them (a SedsKernelArrays)."""
        require_fitted(self, "A_", _HOW_TO_FIT)
        return SedsKernelArrays(*self._kernel_args)

    # ------------------------------------------------------------- evaluation

    def _points(self, x) -> tuple[np.ndarray, bool]:
        """``x`` checked as one point (d,) or rows (N, d) of model coordinates; single flag."""
        try:
            d = self.n_features_in_
        except AttributeError:
            require_fitted(self, "A_", _HOW_TO_FIT)
            raise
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
            out = self._derivs_batch(x, order, scale)
        return self._finite_result(out, x, single, "derivatives")

    def _single(self, x: np.ndarray, order: int, s: float) -> np.ndarray:
        if not COMPILED:
            return self._derivs_single(x, order, s)
        out = np.empty((order, x.shape[0]))
        point_derivatives(x, order, s, *self._kernel_args, out)
        return out

    def _derivs_batch(self, X: np.ndarray, order: int, s: float) -> np.ndarray:
        N, d = X.shape
        dd = d * d
        out = np.empty((order, N, d))
        l = self._log_weights(X)
        ref = l.argmax(axis=1)
        rows = np.arange(N)
        w = np.exp(l - l[rows, ref][:, None])
        h = w / w.sum(axis=1, keepdims=True)
        hs = [h]  # h^(j), j = 0..n
        abar = []  # (Abar_j, bbar_j)
        dl = [None]  # l^(j) shifted by the dominant Gaussian's, j >= 1
        us = [None]  # u^(j) = (log h)^(j), j >= 1
        m = h @ self._w_ab
        abar.append((m[:, :dd].reshape(N, d, d), m[:, dd:]))
        out[0] = np.einsum("nij,nj->ni", abar[0][0], X) + abar[0][1]
        out[0] *= s
        for n in range(1, order):
            # l^(n) along the flow: bilinear forms in (xi - mu_k, xi^(n)) and (xi^(j), xi^(n-j)).
            Dn = out[n - 1]
            F = X[:, :, None] * Dn[:, None, :]
            for j in range(1, n):
                F = F + (0.5 * comb(n, j)) * (out[j - 1][:, :, None] * out[n - j - 1][:, None, :])
            feat = np.concatenate([F.reshape(N, dd), Dn], axis=1)
            ln = feat @ self._w_dlog
            ln -= ln[rows, ref][:, None]
            dl.append(ln)
            Ln = np.zeros(N)
            for j in range(n):
                Ln += comb(n - 1, j) * np.einsum("nk,nk->n", hs[j], dl[n - j])
            us.append(ln - Ln[:, None])
            hn = np.zeros_like(h)
            for j in range(n):
                hn += comb(n - 1, j) * hs[j] * us[n - j]
            hs.append(hn)
            m = hn @ self._w_ab
            abar.append((m[:, :dd].reshape(N, d, d), m[:, dd:]))
            acc = np.einsum("nij,nj->ni", abar[n][0], X) + abar[n][1]
            for j in range(n):
                acc += comb(n, j) * np.einsum("nij,nj->ni", abar[j][0], out[n - j - 1])
            out[n] = s * acc
        return out

    def _derivs_single(self, x: np.ndarray, order: int, s: float) -> np.ndarray:
        # Same recursion as _derivs_batch for one point, with 1-D arrays: numpy's
        # per-call overhead dominates here, so it uses as few calls as possible.
        d = x.shape[0]
        dd = d * d
        out = np.empty((order, d))
        phi = np.empty(1 + d + len(self._tri[0]))
        phi[0] = 1.0
        phi[1 : 1 + d] = x
        phi[1 + d :] = x[self._tri[0]] * x[self._tri[1]]
        l = self._w_log_t @ phi
        ref = l.argmax()
        w = np.exp(l - l[ref])
        h = w / w.sum()
        m = self._w_ab_t @ h
        abar = [m[:dd].reshape(d, d)]
        bbar = [m[dd:]]
        out[0] = s * (abar[0] @ x + bbar[0])
        if order == 1:
            return out
        hs = [h]
        dl = [None]
        us = [None]
        feat = np.empty(dd + d)
        for n in range(1, order):
            Dn = out[n - 1]
            F = np.outer(x, Dn)
            for j in range(1, n):
                F += (0.5 * comb(n, j)) * np.outer(out[j - 1], out[n - j - 1])
            feat[:dd] = F.ravel()
            feat[dd:] = Dn
            ln = self._w_dlog_t @ feat
            ln -= ln[ref]
            dl.append(ln)
            Ln = hs[0] @ ln
            for j in range(1, n):
                Ln += comb(n - 1, j) * (hs[j] @ dl[n - j])
            un = ln - Ln
            us.append(un)
            hn = h * un
            for j in range(1, n):
                hn += comb(n - 1, j) * hs[j] * us[n - j]
            hs.append(hn)
            m = self._w_ab_t @ hn
            abar.append(m[:dd].reshape(d, d))
            acc = abar[n] @ x + m[dd:]
            for j in range(n):
                acc += comb(n, j) * (abar[j] @ out[n - j - 1])
            out[n] = s * acc
        return out

    # -------------------------------------------------------------- stability

    def stability(self) -> StabilityReport:
        """Both stability conditions (4.6) as numbers; see :class:`StabilityReport`."""
        return StabilityReport(self.stability_margin(), self.attractor_residual())

    def stability_margin(self) -> float:
        """``max_k lambda_max(A_k + A_k^T)``; negative means (4.6b) holds for every k."""
        require_fitted(self, "A_", _HOW_TO_FIT)
        sym = self.A_ + self.A_.transpose(0, 2, 1)
        return float(np.linalg.eigvalsh(sym)[:, -1].max())

    def attractor_residual(self) -> float:
        """``max_k ||b_k + A_k xi*||_inf``: how far condition (4.6a) is from holding."""
        require_fitted(self, "A_", _HOW_TO_FIT)
        return float(np.abs(self.b_ + self.A_ @ self.attractor_).max())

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
        d = self.n_features_in_
        lam = np.linalg.eigvalsh(self.A_ + self.A_.transpose(0, 2, 1))[:, -1]
        bad = np.flatnonzero(~(lam < 0.0))
        if bad.size:
            k = int(bad[np.argmax(np.where(np.isnan(lam[bad]), np.inf, lam[bad]))])
            return (
                f"A_[{k}] + A_[{k}]^T has eigenvalue {lam[k]:.3g} >= 0, so (4.6b) fails "
                f"({bad.size} of {len(lam)} Gaussians)"
            )
        residual = np.abs(self.b_ + self.A_ @ self.attractor_).max(axis=1)
        tol = atol * max(1.0, float(np.abs(self.means_[:, d:]).max()))
        bad = np.flatnonzero(~(residual <= tol))
        if bad.size:
            k = int(bad[np.argmax(residual[bad])])
            return (
                f"the attractor residual ||b_[{k}] + A_[{k}] xi*||_inf = {residual[k]:.3g} "
                f"exceeds {tol:.3g}, so (4.6a) fails ({bad.size} of {len(residual)} Gaussians)"
            )
        return None

    # --------------------------------------------------------------- file I/O

    def save(self, path: str | os.PathLike) -> os.PathLike:
        """Write the model to an ``.npz`` model file (kind "SEDS", version 1).

        File format (see :mod:`seds_drake.core.model_io` for the container):

        ===============  ==================  ===================================
        array            shape               content
        ===============  ==================  ===================================
        ``priors``       (K,)                positive, summing to 1
        ``means``        (K, 2d)             joint means (mu_xi, mu_xi_dot)
        ``covariances``  (K, 2d, 2d)         SPD joint covariances
        ``attractor``    (d,)                xi* in model coordinates
        ===============  ==================  ===================================

        ``meta`` (JSON) holds ``params`` (the hyperparameters) and
        ``fit_info`` (training information, JSON-converted).  ``A_`` and
        ``b_`` are derived on load, so a file cannot hold an inconsistent
        pair.  Returns the path written.
        """
        require_fitted(self, "A_", _HOW_TO_FIT)
        meta = {
            "params": _jsonable(self.get_params()),
            "fit_info": _jsonable(getattr(self, "fit_info_", None)),
            "dim": int(self.n_features_in_),
            "n_components": int(self.priors_.shape[0]),
        }
        arrays = {
            "priors": self.priors_,
            "means": self.means_,
            "covariances": self.covariances_,
            "attractor": self.attractor_,
        }
        return save_model(path, _KIND, _VERSION, arrays, meta)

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
            that are not SPD, invalid hyperparameters, or a model that fails
            its stability conditions (4.6) (:meth:`require_stable`).
        """
        _, arrays, meta = load_model(path, _KIND, frozenset({_VERSION}))
        priors = require_array(arrays, "priors", (None,), path)
        K = priors.shape[0]
        means = require_array(arrays, "means", (K, None), path)
        D = means.shape[1]
        if D == 0 or D % 2:
            raise ValueError(f"{path}: means have {D} columns; expected an even number 2d > 0")
        covariances = require_array(arrays, "covariances", (K, D, D), path)
        attractor = require_array(arrays, "attractor", (D // 2,), path)
        params = meta.get("params", {})
        if not isinstance(params, dict) or set(params) - set(cls._PARAM_NAMES):
            raise ValueError(f"{path}: metadata 'params' is malformed")
        if isinstance(params.get("eigenvalue_bounds"), list):
            params["eigenvalue_bounds"] = tuple(params["eigenvalue_bounds"])
        try:
            _hyperparameters(params)
        except ValueError as err:
            raise ValueError(f"{path}: metadata 'params' is invalid: {err}") from None
        model = cls(**params)
        try:
            model._set_gmm(priors, means, covariances, attractor)
            model.require_stable()
        except ValueError as err:
            raise ValueError(f"{path}: {err}") from None
        if meta.get("fit_info") is not None:
            model.fit_info_ = meta["fit_info"]
        return model


# The binomial coefficients C(n, j) of the derivative recursion (the kernel's too).
_BINOM = np.array(
    [[comb(n, j) for j in range(_MAX_ORDER + 1)] for n in range(_MAX_ORDER + 1)], float
)


def _hyperparameters(params: dict[str, Any]) -> None:
    """Check hyperparameters read from a file by :func:`seds_drake.training.fit_seds`'s rules.

    ``FitSettings`` holds those rules; the integer, tolerance and flag fields
    are checked here first because ``FitSettings`` converts rather than rejects
    them (``int(2.5)``).
    """
    from seds_drake.training.fit import FitSettings

    for name in ("n_components", "n_restarts", "max_iterations", "n_jobs"):
        if name in params:
            as_int(params[name], name)
    if params.get("random_state") is not None:
        as_int(params["random_state"], "random_state")
    if params.get("tol") is not None:  # None: the solver's default
        as_positive(params["tol"], "tol")
    if not isinstance(params.get("verbose", False), bool):
        raise ValueError(f"verbose must be true or false, got {params['verbose']!r}")
    FitSettings(**params)


def _text(x: np.ndarray) -> str:
    return "[" + ", ".join(f"{v:.3g}" for v in x.tolist()) + "]"


def _jsonable(value: Any) -> Any:
    """Convert numpy scalars/arrays (and tuples) inside ``value`` to JSON types."""
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, float) and not np.isfinite(value):
        return str(value)
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    return str(value)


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

    For each Gaussian: ``mu_xi`` uniform in ``[-extent, extent]^d``;
    ``Sigma_xi,xi = R diag(lambda) R^T`` with standard deviations
    ``sqrt(lambda)`` uniform in ``width * extent``; a stable
    ``A_k = -(S_k + c_k I) + W_k`` with ``S_k`` SPD, ``c_k`` uniform in
    ``contraction`` and ``W_k`` skew (so ``A_k + A_k^T = -2 (S_k + c_k I)``);
    ``Sigma_xi_dot,xi = A_k Sigma_xi,xi``, ``Sigma_xi_dot,xi_dot =
    A_k Sigma_xi,xi A_k^T + Q_k`` with ``Q_k`` SPD (so the joint covariance
    is SPD by its Schur complement) and ``mu_xi_dot = A_k (mu_xi - xi*)``.

    Parameters
    ----------
    n_components : int
        K >= 1.
    dim : int
        d >= 1.
    rng : numpy Generator, int seed or None
    extent : float
        Half-width of the box holding the means.
    attractor : array of shape (d,), optional
        xi* (default zeros).
    width : (float, float)
        Range of the Gaussians' standard deviations, relative to ``extent``.
    contraction : (float, float)
        Range of ``c_k``, the guaranteed contraction rate (1/s).
    rotation : float
        Magnitude of the skew part ``W_k`` relative to ``c_k``.

    Returns
    -------
    SEDS
    """
    K = as_int(n_components, "n_components", minimum=1)
    d = as_int(dim, "dim", minimum=1)
    as_positive(extent, "extent")
    for name, (low, high) in (("width", width), ("contraction", contraction)):
        if not as_positive(low, f"{name}[0]") <= as_positive(high, f"{name}[1]"):
            raise ValueError(f"{name} must be a range (low, high), low <= high, got {low, high}")
    rng = np.random.default_rng(rng)
    xs = np.zeros(d) if attractor is None else as_vector(attractor, d, "attractor")
    mu_x = rng.uniform(-extent, extent, size=(K, d))
    Q, _ = np.linalg.qr(rng.standard_normal((K, d, d)))
    std = rng.uniform(width[0], width[1], size=(K, d)) * extent
    s_xx = (Q * std[:, None, :] ** 2) @ Q.transpose(0, 2, 1)
    G = rng.standard_normal((K, d, d)) / np.sqrt(d)
    S = 0.5 * G @ G.transpose(0, 2, 1)
    c = rng.uniform(contraction[0], contraction[1], size=K)
    Wr = rng.standard_normal((K, d, d))
    W = 0.5 * rotation * c[:, None, None] * (Wr - Wr.transpose(0, 2, 1)) / np.sqrt(d)
    A = -(S + c[:, None, None] * np.eye(d)) + W
    s_vx = A @ s_xx
    noise = rng.standard_normal((K, d, d)) * (0.1 * extent * c[:, None, None])
    s_vv = A @ s_xx @ A.transpose(0, 2, 1) + noise @ noise.transpose(0, 2, 1)
    s_vv += (0.01 * extent * c[:, None, None]) ** 2 * np.eye(d)
    cov = np.block([[s_xx, s_vx.transpose(0, 2, 1)], [s_vx, s_vv]])
    cov = 0.5 * (cov + cov.transpose(0, 2, 1))
    mu_v = np.einsum("kij,kj->ki", A, mu_x - xs)
    priors = rng.dirichlet(np.full(K, 2.0))
    priors = np.maximum(priors, 1e-3)
    priors /= priors.sum()
    return SEDS.from_gmm(priors, np.hstack([mu_x, mu_v]), cov, attractor=xs)
