"""QuatDS: a stable orientation motion generator on unit quaternions (thesis 4.5).

The model (4.38) is a discrete dynamical system in the tangent space of the
attractor ``q_att``::

    x        = log_{q_att}(q)                       (3-vector, body basis at q_att)
    f(q)     = sum_k gamma_k(q) A_k x               (4.38), rad/s in the sphere's metric
    q_des    = exp_q( Gamma_{q_att -> q}( dt f ) )  (Algorithm 1)
    omega    = quat2rotvec( q* o q_des ) / dt       (Algorithm 1, body frame)

with ``gamma_k`` the posteriors (4.42) of a GMM whose Gaussians live on the
manifold (Frechet means (4.39), tangent covariances (4.40)).

Fitting (:meth:`QuatDS.fit`) is done by
:func:`seds_drake.training.quatds.fit_quatds`: sign repair, attractor, EM in
the tangent space, Algorithm 2 labels, and the ``A_k`` by least squares
under one LMI per component (a convex SDP).

Stability: why the constraint implies convergence
-------------------------------------------------
The Lyapunov matrix of (4.43) is fixed to ``P = I``, and (4.43) is imposed on
the one-step transition matrices ``M_k = I + dt A_k`` with a margin,
``M_k M_k^T <= rho^2 I`` with ``rho = 1 - min_rate * dt < 1`` for every k.
That set of ``M`` is convex (an LMI in ``M`` by the Schur complement), so
the condition holds for every convex combination ``M(q) = sum_k gamma_k(q) M_k``
(which contains the double sum of (4.43)).

``P = I`` is chosen because it makes Algorithm 1 itself provably stable, not
only a linearisation of it.  Let ``V(q) = d(q_att, q)^2`` (geodesic distance
between rotations).  On S^3 (sectional curvature 1 >= 0) ``d_p^2 / 2`` is
1-semiconcave along every geodesic, so for the step
``q+ = exp_q(v)``, ``v = Gamma_{q_att->q}(dt f)``, and since
``grad (d^2/2)(q) = -log_q(q_att) = Gamma_{q_att->q}(x)`` and parallel transport
is an isometry::

    d(q_att, q+)^2 <= |x|^2 + 2 <x, dt f> + |dt f|^2 = |M(q) x|^2 <= rho^2 V(q).

Choosing the hemisphere of ``q_att`` can only lower ``V``.  A rollout with a
step ``dt' <= dt`` moves a fraction ``dt'/dt`` along the same geodesic and
contracts by ``(1 - dt'/dt) + (dt'/dt) rho < 1``; larger steps are not
covered by the certificate.  A learned ``P != I`` would certify only the
tangent-space update ``exp_{q_att}(x + dt f)``, not Algorithm 1, because the
differential of ``exp_{q_att}`` shrinks directions orthogonal to ``x``.

Arbitrary goals (thesis, future work 1)
--------------------------------------
Left multiplication is an isometry of S^3 that leaves body-frame angular
velocities unchanged.  For a run-time target ``g`` the model is evaluated at
``q_att o g* o q`` (the orientation relative to the goal, re-expressed
relative to the attractor); the body-frame angular velocity it returns is the
one at ``q``, and the flow converges to ``g`` with the same certificate.

The vector field is discontinuous on the set of rotations exactly 180
degrees away from the target (there ``x`` and ``-x`` describe the same
rotation); no continuous globally stable field on SO(3) exists.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np

from seds_drake.core import quaternion as Q
from seds_drake.core.model_io import load_model, require_array, save_model
from seds_drake.core.validation import (
    as_choice,
    as_covariances,
    as_int,
    as_positive,
    as_priors,
    as_unit_quaternions,
    require_fitted,
)
from seds_drake.kernels.quatds import angular_velocity_toward
from seds_drake.training.mixture import (
    contraction,
    exp_identity,
    left_matrix,
    log_identity,
    multiply,
    posterior_factors,
    posteriors,
    step_norms,
)
from seds_drake.training.quatds import HYPERPARAMETERS, fit_quatds, validate_hyperparameters

_FORMAT_VERSION = 1
_KIND = "QuatDS"
_FRAMES = ("body", "world")
_CONJ = np.array([1.0, -1.0, -1.0, -1.0])
_HOW_TO_FIT = "fit or load"


class QuatDSKernelArrays(NamedTuple):
    """What the compiled QuatDS kernel (:mod:`seds_drake.kernels.quatds`) takes.

    Attributes
    ----------
    attractor : array of shape (4,)
        The attractor orientation (w, x, y, z).
    means : array of shape (K, 4)
        The Gaussians' mean orientations.
    chol_inv : array of shape (K, 3, 3)
        Inverse Cholesky factors of their tangent-space covariances.
    log_norm : array of shape (K,)
        Their log normalisers, with the priors.
    A : array of shape (K, 3, 3)
        The local linear systems.
    dt : float
        The sampling step the model was fitted at, s.
    """

    attractor: np.ndarray
    means: np.ndarray
    chol_inv: np.ndarray
    log_norm: np.ndarray
    A: np.ndarray
    dt: float


class QuatDS:
    """Stable orientation dynamical system on unit quaternions (thesis 4.5).

    Parameters
    ----------
    n_components : int
        Number of Gaussians K of the mixing GMM.
    random_state : int
        Seed of the EM initialisation.
    dt : float, optional
        The period of Algorithm 1 (seconds): the model predicts the
        orientation ``dt`` ahead and divides by it.  Default: the median
        sample period of the training data.
    min_rate : float
        Guaranteed contraction rate of the geodesic distance to the target,
        in 1/s: every step of length ``dt`` shrinks it by at least
        ``rho = 1 - min_rate * dt``.
    reg_covar : float
        Added to the diagonal of every tangent covariance (rad^2).
    max_step_deg : float
        Largest accepted rotation between consecutive samples (after sign
        repair); larger jumps are reported as errors.
    ridge : float
        Relative weight of ``||A_k||_F^2`` (scaled by the mean diagonal of the
        component's block of the least-squares Hessian) added to the mean
        squared label error, so that directions the data leave free are
        determined.

    Attributes
    ----------
    attractor_ : array of shape (4,)
        Learned attractor (Frechet mean of the final orientations).
    priors_ : array of shape (K,)
    means_ : array of shape (K, 4)
        Frechet means of the Gaussians on S^3 (hemisphere of ``attractor_``).
    covariances_ : array of shape (K, 3, 3)
        Covariances (4.40) of ``log_{means_k}``, in the body basis at each mean.
    A_ : array of shape (K, 3, 3)
        System matrices (4.38) acting on ``log_{attractor_}`` in the body basis.
    dt_ : float
        Period of Algorithm 1.
    contraction_ : float
        ``max_k ||I + dt_ A_k||_2``, verified < 1 after the fit.
    trajectories_ : list of arrays of shape (T_i, 4)
        Training trajectories after the sign repair and the shift to the
        attractor (not saved by :meth:`save`).
    """

    def __init__(
        self,
        n_components: int = 4,
        *,
        random_state: int = 0,
        dt: float | None = None,
        min_rate: float = 0.5,
        reg_covar: float = 1e-6,
        max_step_deg: float = 30.0,
        ridge: float = 1e-6,
    ) -> None:
        self.n_components = n_components
        self.random_state = random_state
        self.dt = dt
        self.min_rate = min_rate
        self.reg_covar = reg_covar
        self.max_step_deg = max_step_deg
        self.ridge = ridge

    _PARAM_NAMES = tuple(HYPERPARAMETERS)

    @classmethod
    def validated_params(cls, **params) -> dict:
        """The hyperparameters given, checked and converted (``ValueError`` naming a bad one).

        The one check of them, :func:`seds_drake.training.quatds.validate_hyperparameters`.
        """
        return validate_hyperparameters(**params)

    # ------------------------------------------------------------------ fitting

    def fit(self, demonstrations: Sequence) -> QuatDS:
        """Learn the model from orientation demonstrations.

        The fit is :func:`seds_drake.training.quatds.fit_quatds` with this
        model's hyperparameters.

        Parameters
        ----------
        demonstrations : sequence
            ``seds_drake.data.Demonstration`` records with ``q`` set, or
            ``(t, q)`` pairs with ``t`` of shape (T,) and ``q`` of shape (T, 4)
            (unit quaternions, scalar first).  Sign flips ``q -> -q`` between
            samples are repaired; zero, non-unit (beyond 1e-3) or NaN
            quaternions and rotations of more than ``max_step_deg`` between
            samples raise ``ValueError``.

        Returns
        -------
        self
        """
        fitted = fit_quatds(
            demonstrations,
            n_components=self.n_components,
            random_state=self.random_state,
            dt=self.dt,
            min_rate=self.min_rate,
            reg_covar=self.reg_covar,
            max_step_deg=self.max_step_deg,
            ridge=self.ridge,
        )
        self.attractor_ = fitted.attractor
        self.priors_ = fitted.priors
        self.means_ = fitted.means
        self.covariances_ = fitted.covariances
        self.A_ = fitted.A
        self.dt_ = fitted.dt
        self.trajectories_ = fitted.trajectories
        self._prepare()
        return self

    def _prepare(self) -> None:
        """Cache what every evaluation needs (Cholesky factors of the covariances)."""
        for name in ("attractor_", "means_", "A_"):
            setattr(self, name, np.ascontiguousarray(getattr(self, name), dtype=float))
        self._chol_inv, self._log_norm, self._conj_means_left = posterior_factors(
            self.priors_, self.means_, self.covariances_
        )
        self._identity = np.array([1.0, 0.0, 0.0, 0.0])
        self._conj_att_left = left_matrix(Q.conjugate(self.attractor_))
        self.contraction_ = contraction(self.A_, self.dt_)

    def kernel_arrays(self) -> QuatDSKernelArrays:
        """The fitted model's arrays as the compiled kernel takes them (a QuatDSKernelArrays)."""
        require_fitted(self, "A_", _HOW_TO_FIT)
        return QuatDSKernelArrays(
            self.attractor_, self.means_, self._chol_inv, self._log_norm, self.A_, float(self.dt_)
        )

    # ------------------------------------------------------------------ evaluation

    def require_stable(self) -> QuatDS:
        """``self`` if every step matrix contracts, ``||I + dt_ A_k||_2 < 1``; else ValueError.

        That is the certificate of the module documentation; the message
        names the component with the largest norm.  Used by
        :func:`seds_drake.core.validation.require_stable_model`.
        """
        require_fitted(self, "A_", _HOW_TO_FIT)
        norms = step_norms(self.A_, self.dt_)
        bad = np.flatnonzero(~(norms < 1.0))
        if bad.size:
            k = int(bad[np.argmax(np.where(np.isnan(norms[bad]), np.inf, norms[bad]))])
            raise ValueError(
                f"QuatDS model is not stable (not contracting): ||I + dt_ A_[{k}]||_2 = "
                f"{norms[k]:.4g} >= 1, "
                f"so the contraction fails ({bad.size} of {len(norms)} Gaussians)"
            )
        return self

    def _model_frame(self, q, target) -> tuple[np.ndarray, np.ndarray, bool]:
        """Validated input, its image in the attractor's frame (hemisphere-aligned), single flag."""
        require_fitted(self, "A_", _HOW_TO_FIT)
        qq = as_unit_quaternions(q, "q")
        single = qq.ndim == 1
        qq = np.atleast_2d(qq)
        qm = qq
        if target is not None:
            g = as_unit_quaternions(target, "target")
            if g.shape != (4,) and g.shape != qq.shape:
                raise ValueError(f"target must have shape (4,) or {qq.shape}, got {g.shape}")
            qm = multiply(multiply(self.attractor_, g * _CONJ), qq)
        return qq, qm * np.where(qm @ self.attractor_ < 0.0, -1.0, 1.0)[:, None], single

    def _posteriors_model(self, qm: np.ndarray) -> np.ndarray:
        """gamma_k (4.42) of hemisphere-aligned model-frame orientations (n, 4); shape (n, K)."""
        return posteriors(qm, self._chol_inv, self._log_norm, self._conj_means_left)

    def _velocity_model(self, qm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``e = att* o qm`` (n, 4) and f (4.38) in the body basis at the attractor (n, 3)."""
        e = qm @ self._conj_att_left.T
        x = log_identity(e)
        gamma = self._posteriors_model(qm)
        return e, np.einsum("nk,kij,nj->ni", gamma, self.A_, x)

    def _omega_body_model(self, qm: np.ndarray) -> np.ndarray:
        """Algorithm 1 in the body frame, for hemisphere-aligned model-frame orientations (n, 4).

        Left multiplication by ``att*`` is an isometry, so Algorithm 1 is evaluated
        at the identity: transport ``(0, dt f)`` from 1 to ``e = att* o q`` with
        ``Gamma_{1->e}(w) = w - (e.w)/(1 + e_w) (1 + e)``, then
        ``q* o exp_q(v) = exp_1(e* o v)`` and ``quat2rotvec(exp_1((0, b))) = 2 b``
        for ``|b| < pi/2``.  No trigonometry beyond the log of ``e``.
        """
        e, f = self._velocity_model(qm)
        w = np.zeros_like(e)
        w[:, 1:] = self.dt_ * f
        coef = np.sum(e[:, 1:] * w[:, 1:], axis=1, keepdims=True) / (1.0 + e[:, :1])
        v = w - coef * (e + np.array([1.0, 0.0, 0.0, 0.0]))
        b = multiply(e * _CONJ, v)[:, 1:]
        nb = np.linalg.norm(b, axis=1, keepdims=True)
        # exact quat2rotvec of exp_1(b) for any |b| (the short way round)
        scale = np.where(nb > np.pi / 2, (nb - np.pi) / np.maximum(nb, 1e-300), 1.0)
        return 2.0 * b * scale / self.dt_

    def posteriors(self, q, target=None) -> np.ndarray:
        """Mixing weights gamma_k (4.42) of orientations ``q`` (4,) or (n, 4) -> (K,) or (n, K)."""
        _, qm, single = self._model_frame(q, target)
        out = self._posteriors_model(qm)
        return out[0] if single else out

    def predict_tangent(self, q, target=None) -> np.ndarray:
        """Model output (4.38): the desired displacement over one period ``dt_``.

        Parameters
        ----------
        q : array_like of shape (4,) or (n, 4)
            Orientations.
        target : array_like of shape (4,) or (n, 4), optional
            Goal orientation; default ``attractor_``.

        Returns
        -------
        array of shape (4,) or (n, 4)
            Tangent vectors at the target (``attractor_`` by default), 4-vectors
            orthogonal to it, in radians of the sphere (half rotation angles).
        """
        _, qm, single = self._model_frame(q, target)
        out = Q.body_to_tangent(self.attractor_, self.dt_ * self._velocity_model(qm)[1])
        if target is not None:
            # T_att -> T_target by the same left multiplication that maps att onto the target
            g = as_unit_quaternions(target, "target")
            out = Q.multiply(Q.multiply(g, Q.conjugate(self.attractor_)), out)
        return out[0] if single else out

    def angular_velocity(self, q, target=None, frame: str = "body") -> np.ndarray:
        """Desired angular velocity by Algorithm 1.

        Parameters
        ----------
        q : array_like of shape (4,) or (n, 4)
            Current orientations (unit, scalar first; ``q`` and ``-q`` alike).
        target : array_like of shape (4,) or (n, 4), optional
            Goal orientation at run time; default ``attractor_``.
        frame : {"body", "world"}
            Express omega in the body frame of ``q`` (Algorithm 1) or in the
            world frame (``R(q) omega_body``).

        Returns
        -------
        array of shape (3,) or (n, 3)
            Angular velocity in rad/s.
        """
        if frame not in _FRAMES:
            as_choice(frame, _FRAMES, "frame")
        if np.shape(q) == (4,) and (target is None or np.shape(target) == (4,)):
            return self._angular_velocity_point(q, target, frame == "world")
        qq, qm, single = self._model_frame(q, target)
        omega = self._omega_body_model(qm)
        if frame == "world":
            pure = np.concatenate([np.zeros((len(omega), 1)), omega], axis=1)
            omega = multiply(multiply(qq, pure), qq * _CONJ)[:, 1:]
        return omega[0] if single else omega

    def _angular_velocity_point(self, q, target, world: bool) -> np.ndarray:
        """One quaternion through the compiled kernel (same result as the batched path)."""
        require_fitted(self, "A_", _HOW_TO_FIT)
        as_unit_quaternions(q, "q")  # the kernel normalises q itself
        q = np.asarray(q, dtype=float)
        if target is None:
            target, use_target = self._identity, False
        else:
            as_unit_quaternions(target, "target")
            target = np.asarray(target, dtype=float)
            use_target = True
        out = np.empty(3)
        angular_velocity_toward(
            q,
            target,
            use_target,
            world,
            self.attractor_,
            self.means_,
            self._chol_inv,
            self._log_norm,
            self.A_,
            self.dt_,
            out,
        )
        return out

    def rollout(self, q0, dt: float, steps: int, target=None) -> np.ndarray:
        """Integrate the body-frame angular velocity: ``q_{i+1} = q_i o exp(omega_i dt)``.

        Parameters
        ----------
        q0 : array_like of shape (4,) or (n, 4)
            Initial orientations (each rollout keeps the sign of its start).
        dt : float
            Integration step in seconds; the stability certificate covers
            ``dt <= dt_`` (see the module documentation).
        steps : int
            Number of steps.
        target : array_like of shape (4,), optional
            Goal orientation; default ``attractor_``.

        Returns
        -------
        array of shape (steps + 1, 4) or (n, steps + 1, 4)
        """
        dt = as_positive(dt, "dt")
        steps = as_int(steps, "steps", minimum=0)
        qq, _, single = self._model_frame(q0, target)
        if target is not None:
            g = as_unit_quaternions(target, "target")
            if g.shape != (4,):
                raise ValueError(f"rollout takes one target of shape (4,), got {g.shape}")
            shift = Q.multiply(self.attractor_, Q.conjugate(g))
        out = np.empty((int(steps) + 1,) + qq.shape)
        out[0] = qq
        q = qq
        for i in range(int(steps)):
            qm = q if target is None else multiply(shift, q)
            qm = qm * np.where(qm @ self.attractor_ < 0.0, -1.0, 1.0)[:, None]
            q = multiply(q, exp_identity(0.5 * dt * self._omega_body_model(qm)))
            q /= np.linalg.norm(q, axis=1, keepdims=True)
            out[i + 1] = q
        out = np.swapaxes(out, 0, 1)
        return out[0] if single else out

    def lyapunov(self, q, target=None) -> np.ndarray:
        """Lyapunov function ``V(q) = d(target, q)^2`` (rad^2, double cover), shape (n,) or ()."""
        _, qm, single = self._model_frame(q, target)
        v = Q.geodesic_distance(self.attractor_, qm, double_cover=True) ** 2
        return v[0] if single else v

    # ------------------------------------------------------------------ files

    def save(self, path: str | os.PathLike) -> Path:
        """Write the model as a ``QuatDS`` version-1 file (see :mod:`seds_drake.core.model_io`)."""
        require_fitted(self, "A_", _HOW_TO_FIT)
        arrays = {
            "attractor": self.attractor_,
            "priors": self.priors_,
            "means": self.means_,
            "covariances": self.covariances_,
            "A": self.A_,
            "dt": np.array(self.dt_),
        }
        meta = {
            "n_components": int(self.n_components),
            "random_state": int(self.random_state),
            "dt": self.dt,
            "min_rate": float(self.min_rate),
            "reg_covar": float(self.reg_covar),
            "max_step_deg": float(self.max_step_deg),
            "ridge": float(self.ridge),
            "units": {"A": "1/s", "dt": "s", "covariances": "rad^2 (half-angle tangent space)"},
        }
        return save_model(path, _KIND, _FORMAT_VERSION, arrays, meta)

    @classmethod
    def load(cls, path: str | os.PathLike) -> QuatDS:
        """Read a model written by :meth:`save`, validating everything.

        Raises
        ------
        FileNotFoundError
            If there is no file.
        ValueError
            Naming the file and the problem: not a model file, another kind
            or version, wrong shapes, NaN or complex entries, priors that are
            not a distribution, non-unit quaternions, covariances that are not
            SPD, invalid hyperparameters in the metadata, or a model that is
            not contracting (:meth:`require_stable`).
        """
        _, arrays, meta = load_model(path, _KIND, {_FORMAT_VERSION})
        priors = require_array(arrays, "priors", (None,), path)
        k = len(priors)
        att = require_array(arrays, "attractor", (4,), path)
        means = require_array(arrays, "means", (k, 4), path)
        covs = require_array(arrays, "covariances", (k, 3, 3), path)
        mats = require_array(arrays, "A", (k, 3, 3), path)
        dt = require_array(arrays, "dt", (), path)
        try:
            priors = as_priors(priors, "priors")
            att = as_unit_quaternions(att, "attractor")
            means = as_unit_quaternions(means, "means")
            covs = as_covariances(covs, "covariances", (k, 3, 3))
            dt = as_positive(dt, "dt")
        except ValueError as err:
            raise ValueError(f"{path}: {err}") from None
        try:
            params = cls.validated_params(
                **{name: meta[name] for name in cls._PARAM_NAMES if name in meta}
            )
        except ValueError as err:
            raise ValueError(f"{path}: metadata is invalid: {err}") from None
        model = cls(**params)
        model.attractor_ = att
        model.priors_ = priors
        model.means_ = means
        model.covariances_ = covs
        model.A_ = mats
        model.dt_ = dt
        model.trajectories_ = []
        model._prepare()
        try:
            model.require_stable()
        except ValueError as err:
            raise ValueError(f"{path}: {err}") from None
        return model
