"""Fitting a globally stable SEDS: settings, the restart runner and :func:`fit_seds`.

:func:`fit_seds` validates its input once (:class:`FitSettings`), scales the
data to unit RMS, runs the restarts (feasible start, then the program),
keeps the best, maps it back to data units and checks once more that what it
returns is stable and inside the eigenvalue bounds.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, replace

import numpy as np

from seds_drake.core.validation import as_int, as_positive, as_samples, as_vector
from seds_drake.training.bounds import EigenvalueBounds
from seds_drake.training.em import Mixture, solve_em, start_from_gmm
from seds_drake.training.gmm import fit_initial_gmm
from seds_drake.training.info import RestartInfo, TrainingInfo
from seds_drake.training.initialisation import feasible_start
from seds_drake.training.objectives import OBJECTIVES, mse_objective
from seds_drake.training.optimality import kkt_error
from seds_drake.training.parameters import (
    DEFAULT_MARGIN,
    model_stability_margin,
    unpack_parameters,
)
from seds_drake.training.sanity import (
    warn_if_bounds_exceed_data,
    warn_if_flow_misses_demonstrations,
)
from seds_drake.training.solve import (
    DEFAULT_TOLERANCES,
    NLP_SOLVERS,
    SOLVERS,
    check_solver_options,
    default_solver,
    solve_program,
)

# A restart warns when its training velocity MSE exceeds this factor times the
# feasible start's.  The start's A_k are least-squares fits of the velocities,
# so a likelihood solve, which does not minimise that error, may end somewhat
# above it; a blow-up is orders of magnitude.
_MSE_GUARD = 1.25


def _choice(value, choices: tuple[str, ...], what: str) -> str:
    if not isinstance(value, str) or value not in choices:
        raise ValueError(f"unknown {what} {value!r}; choose one of {choices}")
    return value


@dataclass(frozen=True)
class FitSettings:
    """The hyperparameters of a SEDS fit, the one list of them, validated at construction.

    :func:`fit_seds` takes these fields as keyword arguments and
    :class:`~seds_drake.ds.seds.SEDS` as its hyperparameters (its
    ``__init__`` signature is built from them).  Construction validates
    every field and rejects what is not valid (an integer field given 2.5, a
    flag given 1, an unknown solver) rather than converting it; it
    normalises only representations: ``eigenvalue_bounds`` is stored as an
    :class:`~seds_drake.training.bounds.EigenvalueBounds` (from a pair) or
    None, ``solver`` and ``tol`` as the values they resolve to, and
    ``solver_options`` None as ``{}``.

    Attributes
    ----------
    n_components : int
        K >= 1.
    objective : {"likelihood", "mse"}
        Negative log-likelihood (4.17a) or mean squared velocity error.
    eigenvalue_bounds : EigenvalueBounds, (alpha, beta) or None
        Bounds on the eigenvalues of every Sigma_xx, data units squared;
        0 < alpha < beta.  The thesis uses alpha = 1e-3 m^2, beta = 100 alpha
        (``EigenvalueBounds.from_alpha(1e-3)``).
    solver : {"em", "em+snopt", "ipopt", "snopt", "nlopt"} or None
        ``"em"``, the constrained EM of :mod:`seds_drake.training.em`, is
        the default for the likelihood; ``"em+snopt"`` finishes EM's result
        with SNOPT on the Drake program; the others solve the program as a
        Drake MathematicalProgram from the feasible start
        (:mod:`seds_drake.training.solve`), and ``"ipopt"`` is the default
        for the MSE objective, which EM does not optimise.
    n_restarts : int
        Number of initialisations; the best is kept (the thesis used 4).
    max_iterations : int
        Iteration limit (EM iterations, IPOPT iterations, SNOPT major
        iterations, NLopt evaluations; for ``"em+snopt"`` each stage's).
    tol : float or None
        Convergence tolerance, the solver's default when None: for ``"em"``
        (and the EM stage of ``"em+snopt"``, whose SNOPT finish uses SNOPT's
        default) the largest relative decrease of the objective in the last
        iteration (:data:`seds_drake.training.em.DEFAULT_TOL`); for the
        others the solver's optimality tolerance
        (:data:`seds_drake.training.solve.DEFAULT_TOLERANCES`).
    random_state : int or None
        Seed of the first restart; restart r uses ``random_state + r``.
    n_jobs : int
        Restarts run in parallel with joblib when != 1 (-1: every core).
    verbose : bool
        Print restarts and a periodic log of objective, constraint violation
        and elapsed time.
    margin : float
        Stability margin: eig(A_k + A_k^T) <= -margin [1/s], finite, > 0 and
        at most the data's RMS speed over RMS distance to the attractor
        (above, every model would outrun the demonstrations); built into
        the parameterisation.
    temperature : float
        The gating temperature beta in (0, 1]: the model's weights are
        ``h_k ~ (pi_k N(xi | mu_k, Sigma_k))^beta`` (1, the default: (4.5) as
        it is). beta < 1 widens every transition between the Gaussians'
        linear systems 1 / beta-fold, which lowers the flow's jerk there;
        SEDS's stability conditions do not involve the weights
        (docs/design/motor-limits.md). It acts on the evaluation only:
        the likelihood the fit maximises is the joint density's, in which
        the weights do not appear.
    solver_options : dict or None
        Solver options by name (e.g. ``{"limited_memory_max_history": 30}``
        for IPOPT), overriding :mod:`seds_drake.training.solve`'s defaults;
        checked by the solver before any work
        (:func:`~seds_drake.training.solve.check_solver_options`).  ``"em"``
        takes none.

    Raises
    ------
    ValueError
        Naming the first invalid field.
    """

    n_components: int = 5
    objective: str = "likelihood"
    eigenvalue_bounds: EigenvalueBounds | tuple[float, float] | None = None
    solver: str | None = None
    n_restarts: int = 1
    max_iterations: int = 1000
    tol: float | None = None
    random_state: int | None = 0
    n_jobs: int = 1
    verbose: bool = False
    margin: float = DEFAULT_MARGIN
    solver_options: dict | None = None
    temperature: float = 1.0

    def __post_init__(self) -> None:
        objective = _choice(self.objective, OBJECTIVES, "objective")
        solver = default_solver(objective) if self.solver is None else self.solver
        solver = _choice(solver, SOLVERS, "solver")
        if solver.startswith("em") and objective != "likelihood":
            raise ValueError(f"the {solver} solver maximises the likelihood; for objective="
                             f"{objective!r} choose one of {NLP_SOLVERS}")
        tol = DEFAULT_TOLERANCES[solver] if self.tol is None else as_positive(self.tol, "tol")
        if self.random_state is not None:
            as_int(self.random_state, "random_state")
        if not isinstance(self.verbose, (bool, np.bool_)):
            raise ValueError(f"verbose must be true or false, got {self.verbose!r}")
        n_jobs = as_int(self.n_jobs, "n_jobs")
        if n_jobs == 0:
            raise ValueError("n_jobs must not be 0 (1: serial, -1: every core)")
        if objective == "mse" and as_temperature(self.temperature) != 1.0:
            raise ValueError("temperature < 1 needs objective='likelihood': the MSE fit would "
                             "optimise the untempered flow, not the model's")
        options = {} if self.solver_options is None else self.solver_options
        if not isinstance(options, dict) or not all(isinstance(k, str) for k in options):
            raise ValueError("solver_options must be a dict of option names to values")
        for name, value in (
            ("n_components", as_int(self.n_components, "n_components", minimum=1)),
            ("objective", objective),
            ("eigenvalue_bounds", EigenvalueBounds.coerce(self.eigenvalue_bounds)),
            ("solver", solver),
            ("n_restarts", as_int(self.n_restarts, "n_restarts", minimum=1)),
            ("max_iterations", as_int(self.max_iterations, "max_iterations", minimum=1)),
            ("tol", tol),
            ("n_jobs", n_jobs),
            ("verbose", bool(self.verbose)),
            ("margin", as_positive(self.margin, "margin")),
            ("solver_options", dict(options)),
            ("temperature", as_temperature(self.temperature)),
        ):
            object.__setattr__(self, name, value)

    def scaled(self, sx: float, sv: float) -> FitSettings:
        """The settings of the program on positions / ``sx`` and velocities / ``sv``.

        A_k scales by sx/sv and so does the margin; covariance eigenvalues by 1/sx^2.
        """
        bounds = self.eigenvalue_bounds
        return replace(
            self, margin=self.margin * sx / sv,
            eigenvalue_bounds=None if bounds is None else bounds.scaled(sx),
        )

    def seeds(self) -> list[int]:
        """Seeds of the restarts: ``random_state + r`` (a random base when it is None)."""
        if self.random_state is None:
            base = int(np.random.default_rng().integers(2**31 - 1))
        else:
            base = int(self.random_state)
        return [base + r for r in range(self.n_restarts)]


def as_temperature(value) -> float:
    """The gating temperature as a float in (0, 1]; ValueError naming ``temperature`` otherwise."""
    beta = as_positive(value, "temperature")
    if beta > 1.0:
        raise ValueError(f"temperature must be in (0, 1], got {value!r}")
    return beta


@dataclass
class TrainingResult:
    """A trained SEDS mixture in data coordinates.

    Attributes
    ----------
    priors : (K,)
    means : (K, 2d) joint means; velocity means equal A_k (mu_x^k - x*)
    covariances : (K, 2d, 2d)
    attractor : (d,)
    info : TrainingInfo
        How the fit went (:class:`~seds_drake.training.info.TrainingInfo`).
    """

    priors: np.ndarray
    means: np.ndarray
    covariances: np.ndarray
    attractor: np.ndarray
    info: TrainingInfo


def data_scales(xi, xi_dot) -> tuple[float, float]:
    """Scalar position and velocity scales (RMS per coordinate) used to condition the program.

    Only one scalar per signal is used: a common positive factor on A_k
    keeps the sign of every eigenvalue of A_k + A_k^T, whereas a
    per-coordinate scaling would not preserve (4.6b).
    """
    sx = float(np.sqrt(np.mean(np.square(xi))))
    sv = float(np.sqrt(np.mean(np.square(xi_dot))))
    if not (sx > 0 and sv > 0):
        raise ValueError("positions and velocities must not all be zero")
    return sx, sv


# --------------------------------------------------------------------------
# Restarts
# --------------------------------------------------------------------------


def _one_restart(xi, xi_dot, seed: int, index: int, settings: FitSettings,
                 velocity_scale: float) -> tuple[np.ndarray, RestartInfo]:
    """One initialisation + solve on scaled data (attractor at the origin), BLAS on one thread.

    The objective's matrix products are small ((N, D^2) x (D^2, K)); with
    the default BLAS threads they spin against each other and against any
    other load (restarts run in parallel processes instead).
    """
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1):
        return _one_restart_unlimited(xi, xi_dot, seed, index, settings, velocity_scale)


def _one_restart_unlimited(xi, xi_dot, seed, index, settings, velocity_scale):
    t0 = time.perf_counter()
    s = settings
    k, d = s.n_components, xi.shape[1]
    gmm = fit_initial_gmm(xi, xi_dot, k, random_state=seed)
    if s.verbose:
        print(f"restart {index + 1}/{s.n_restarts} (seed {seed})", flush=True)
    label = f"[restart {index + 1}]"
    if s.solver.startswith("em"):
        # Two starts race (solve_em): the local re-fit of feasible_start (the
        # NLP solvers' start) and one constrained M-step from EM's own
        # responsibilities.  EM re-fits every A_k in its first M-step, so the
        # cheaper local re-fit alone is built.
        local = feasible_start(
            xi, xi_dot, k, seed, objective=s.objective, margin=s.margin,
            eigenvalue_bounds=s.eigenvalue_bounds, regressions=("local",), gmm=gmm,
        )
        starts = [Mixture.from_theta(local, k, d, s.margin)]
        try:
            starts.append(start_from_gmm(gmm, xi, xi_dot, s.margin, s.eigenvalue_bounds))
        except np.linalg.LinAlgError:
            pass  # EM's mixture is too degenerate for its own responsibilities to start from
        theta, info = solve_em(
            starts, xi, xi_dot, eigenvalue_bounds=s.eigenvalue_bounds,
            max_iterations=s.max_iterations, tol=s.tol, margin=s.margin, verbose=s.verbose,
            label=label,
        )
        theta0 = local if info["start"] == 0 else starts[1].to_theta(s.margin)
        if s.solver == "em+snopt":
            theta, info = _finish(theta, info, xi, xi_dot, s, label)
    else:
        theta0 = feasible_start(
            xi, xi_dot, k, seed, objective=s.objective, margin=s.margin,
            eigenvalue_bounds=s.eigenvalue_bounds, gmm=gmm,
        )
        theta, info = solve_program(
            theta0, xi, xi_dot, k, objective=s.objective, eigenvalue_bounds=s.eigenvalue_bounds,
            solver=s.solver, max_iterations=s.max_iterations, tol=s.tol, margin=s.margin,
            solver_options=s.solver_options, verbose=s.verbose, label=label,
        )
    kkt = kkt_error(theta, xi, xi_dot, k, s.margin, s.eigenvalue_bounds, s.objective)
    # Quality guard: the likelihood (4.17a) does not measure the GMR velocity
    # error directly, so every restart is also scored by the training-data
    # velocity MSE (4.44), in data units (the program's velocities are / sv).
    to_data = velocity_scale**2
    common = {name: info.pop(name) for name in (
        "objective", "initial_objective", "status", "solver_status", "success", "iterations",
        "evaluations", "constraint_violation", "stability_margin", "fallback")}
    record = RestartInfo(
        seed=int(seed), solver=s.solver, **common,
        mse=mse_objective(theta, xi, xi_dot, k, s.margin)[0] * to_data,
        initial_mse=mse_objective(theta0, xi, xi_dot, k, s.margin)[0] * to_data,
        kkt_error=kkt, time_solve_s=info.pop("time_s"), time_s=time.perf_counter() - t0,
        details=info,
    )
    return theta, record


def _finish(theta_em, em_info: dict, xi, xi_dot, s: FitSettings, label: str):
    """EM's result finished by SNOPT on the Drake program, warm-started there.

    :func:`solve_program` returns the best feasible point it evaluated, and
    EM's result is kept unless the finish lowered the objective, so the
    finish never makes the fit worse; the stability of every A_k holds by
    construction of the decision vector.  SNOPT runs to ``max_iterations``
    major iterations at its default optimality tolerance.  Returns the
    restart's ``(theta, info)``, with EM's own numbers in ``info["em"]``.
    """
    k = s.n_components
    em_summary = {
        "objective": em_info["objective"], "iterations": em_info["iterations"],
        "time_s": em_info["time_s"], "solver_status": em_info["solver_status"],
        "kkt_error": kkt_error(theta_em, xi, xi_dot, k, s.margin, s.eigenvalue_bounds),
    }
    try:
        theta, info = solve_program(
            theta_em, xi, xi_dot, k, objective=s.objective,
            eigenvalue_bounds=s.eigenvalue_bounds, solver="snopt",
            max_iterations=s.max_iterations, tol=DEFAULT_TOLERANCES["snopt"], margin=s.margin,
            solver_options=s.solver_options, verbose=s.verbose, label=label,
        )
    except ValueError:  # EM's point outside what the program's check accepts
        theta, info = theta_em, None
    if info is not None and info["objective"] < em_info["objective"]:
        out = dict(info)
        out["initial_objective"] = em_info["initial_objective"]
        out["iterations"] = em_info["iterations"]  # Drake does not report SNOPT's
        out["time_s"] = em_info["time_s"] + info["time_s"]
    else:
        theta = theta_em
        out = dict(em_info)
        out["solver_status"] += "; the snopt finish did not lower the objective"
    out["em"] = em_summary
    out["finish_time_s"] = None if info is None else info["time_s"]
    return theta, out


def run_restarts(xi, xi_dot, settings: FitSettings, seeds: list[int],
                 velocity_scale: float = 1.0) -> list[tuple[np.ndarray, RestartInfo]]:
    """Every restart's ``(theta, info)`` on scaled data, in parallel with joblib when n_jobs != 1.

    Parameters
    ----------
    xi, xi_dot : arrays of shape (N, d)
        Scaled data, attractor at the origin.
    settings : FitSettings
        The settings of the scaled program (:meth:`FitSettings.scaled`).
    seeds : list of int
        One k-means / EM seed per restart.
    velocity_scale : float
        sv, to report each restart's velocity MSE in data units.
    """
    runs = list(enumerate(seeds))
    if settings.n_jobs != 1 and len(seeds) > 1:
        import os

        from joblib import Parallel, delayed

        from seds_drake.core.processes import in_worker_of

        parent = os.getpid()  # the workers end with this process (and ignore Ctrl-C)
        return Parallel(n_jobs=settings.n_jobs)(
            delayed(in_worker_of)(parent, _one_restart, xi, xi_dot, s, r, settings,
                                  velocity_scale) for r, s in runs
        )
    return [_one_restart(xi, xi_dot, s, r, settings, velocity_scale) for r, s in runs]


def _warn_about_restarts(infos: list[RestartInfo], settings: FitSettings,
                         stacklevel: int) -> None:
    """A RuntimeWarning per restart that fell back or whose velocity MSE blew up."""
    for r, info in enumerate(infos):
        if info.fallback:
            warnings.warn(
                f"SEDS training restart {r + 1} (seed {info.seed}, {settings.solver}): "
                f"{info.status}; {info.fallback}",
                RuntimeWarning,
                stacklevel=stacklevel + 1,
            )
        if info.mse > _MSE_GUARD * info.initial_mse:
            warnings.warn(
                f"SEDS training restart {r + 1} (seed {info.seed}, {settings.solver}, "
                f"{settings.objective}): training velocity MSE {info.mse:.4g} is more than "
                f"{_MSE_GUARD:g} times the feasible start's {info.initial_mse:.4g}; the "
                "model may predict badly between Gaussians",
                RuntimeWarning,
                stacklevel=stacklevel + 1,
            )


# --------------------------------------------------------------------------
# fit_seds
# --------------------------------------------------------------------------


def _check_problem(x: np.ndarray, settings: FitSettings, attractor) -> np.ndarray:
    """What the settings alone cannot check: the data's spread and the attractor.

    Positions with fewer distinct rows than Gaussians (or all equal) give
    EM nothing to fit and the likelihood no maximum; they are refused
    before any work.  Returns the attractor (the origin when None).
    """
    n, d = x.shape
    distinct = len(np.unique(x, axis=0))
    need = max(settings.n_components, 2)
    if distinct < need:
        if settings.n_components > n:
            raise ValueError(f"n_components={settings.n_components} exceeds the number of "
                             f"points ({n})")
        raise ValueError(
            f"x has {distinct} distinct position(s): no spread to fit "
            f"{settings.n_components} Gaussian(s) to (needs at least {need}); "
            f"n_components={settings.n_components} exceeds what the data support"
        )
    if attractor is None:
        return np.zeros(d)
    return as_vector(attractor, d, "attractor")


def _check_margin(settings: FitSettings, sx: float, sv: float) -> None:
    """Refuse a margin that forces every model to outrun the demonstrations.

    eig(A + A^T) <= -margin makes |f(xi)| >= margin/2 |xi| for every
    Gaussian, so above sv / sx (the data's RMS speed over RMS distance to
    the attractor) the model is faster than the demonstrations everywhere.
    """
    limit = sv / sx
    if settings.margin > limit:
        raise ValueError(
            f"margin={settings.margin:g} 1/s is above what the data allow ({limit:.3g} 1/s, "
            "their RMS speed over RMS distance to the attractor): every model would move at "
            "least margin/2 |x - x*|, faster than the demonstrations"
        )


def _unscale(theta, k: int, margin: float, sx: float, sv: float, attractor: np.ndarray):
    """The scaled program's solution in data units: priors, means, covariances and A_k."""
    d = attractor.shape[0]
    u = unpack_parameters(theta, k, d, margin)
    scale = np.concatenate([np.full(d, sx), np.full(d, sv)])
    means = u.means * scale
    means[:, :d] += attractor
    covariances = u.sigma * scale[:, None] * scale[None, :]
    return u.priors.copy(), means, covariances, u.A * (sv / sx)


def _check_trained(A, covariances, bounds: EigenvalueBounds | None) -> float:
    """The program's guarantee, checked once more on what leaves training; the stability margin."""
    margin_now = model_stability_margin(A)
    if not margin_now < 0:
        raise RuntimeError(f"internal error: trained model not stable (margin {margin_now})")
    if bounds is not None:
        d = A.shape[-1]
        bounds.check(np.linalg.eigvalsh(covariances[:, :d, :d]))
    return margin_now


def _summary(infos: list[RestartInfo], best: int, margin_now: float, settings: FitSettings,
             n_points: int, scales: tuple[float, float], t0: float) -> TrainingInfo:
    """The ``info`` of a :class:`TrainingResult`: every restart and the best one's scores."""
    bounds = settings.eigenvalue_bounds
    kept = infos[best]
    return TrainingInfo(
        restarts=infos, best_restart=best, solver=settings.solver,
        objective_kind=settings.objective, objective=kept.objective, status=kept.status,
        converged=kept.status == "solved", kkt_error=kept.kkt_error,
        iterations=kept.iterations, mse=kept.mse, initial_mse=kept.initial_mse,
        stability_margin=margin_now, time_s=time.perf_counter() - t0,
        eigenvalue_bounds=None if bounds is None else bounds.as_tuple(),
        n_points=int(n_points), scales=scales,
    )


def fit_seds(x, x_dot, *, attractor=None, settings: FitSettings | None = None,
             **hyperparameters) -> TrainingResult:
    """Fit a globally stable SEDS to demonstrations, (4.17) with optional (4.33)-(4.34).

    Each restart starts from k-means -> EM (seeded ``random_state + r``) made
    feasible by :func:`~seds_drake.training.initialisation.feasible_start`
    (stable A_k re-fitted to the data), then solves the program; the
    restart with the lowest objective wins.  The default solver, ``"em"``
    (:mod:`seds_drake.training.em`), keeps every iterate feasible and ends
    by its convergence test; every restart reports how it ended
    (``status``: ``"solved"``, ``"iteration limit"`` or ``"failed"``) and
    its first-order optimality error (``kkt_error``,
    :func:`~seds_drake.training.optimality.kkt_error`).  Every restart is
    also scored by its training-data velocity MSE, and one that ends with
    an MSE more than ``_MSE_GUARD`` times its feasible start's warns.  A
    restart that stops at its iteration limit or whose solver fails warns
    too and returns its best feasible iterate (an NLP result outside the
    bounds is repaired by clipping, and ``violation_before_repair`` says by
    how much); the returned mixture always has ``max_k max eig(A_k +
    A_k^T) <= -margin < 0`` and, with bounds, every eigenvalue of
    Sigma_xx^k in [alpha, beta].

    Parameters
    ----------
    x, x_dot : arrays of shape (N, d)
        Positions and velocities of the demonstrations; the positions need
        at least max(K, 2) distinct rows.
    attractor : array of shape (d,) or None
        x*; the origin when None.
    settings : FitSettings or None
        The hyperparameters; or give them by name instead.
    **hyperparameters
        The fields of :class:`FitSettings` (the one description of each).

    Returns
    -------
    TrainingResult

    Raises
    ------
    ValueError
        For invalid hyperparameters, solver options or data (NaN, shapes,
        no spread), before any work.
    """
    x, x_dot = as_samples(x, "x"), as_samples(x_dot, "x_dot")
    if x.shape != x_dot.shape:
        raise ValueError(f"x {x.shape} and x_dot {x_dot.shape} must have the same shape")
    if settings is None:
        settings = FitSettings(**hyperparameters)
    elif hyperparameters:
        raise ValueError("give the hyperparameters either as settings or by name, not both")
    elif not isinstance(settings, FitSettings):
        raise ValueError(f"settings must be a FitSettings, got {type(settings).__name__}")
    check_solver_options(settings.solver, settings.solver_options)
    attractor = _check_problem(x, settings, attractor)
    bounds = settings.eigenvalue_bounds
    warn_if_bounds_exceed_data(x, None if bounds is None else bounds.alpha)
    seeds = settings.seeds()
    t0 = time.perf_counter()
    # The program is solved on data scaled to unit RMS (better conditioned).
    xi = x - attractor
    sx, sv = data_scales(xi, x_dot)
    _check_margin(settings, sx, sv)
    scaled = settings.scaled(sx, sv)
    outs = run_restarts(xi / sx, x_dot / sv, scaled, seeds, velocity_scale=sv)
    infos = [info for _, info in outs]
    _warn_about_restarts(infos, settings, stacklevel=2)
    best = int(np.argmin([info.objective for info in infos]))
    priors, means, covariances, A = _unscale(
        outs[best][0], settings.n_components, scaled.margin, sx, sv, attractor)
    margin_now = _check_trained(A, covariances, settings.eigenvalue_bounds)
    warn_if_flow_misses_demonstrations(x, x_dot, priors, means, covariances, A, attractor)
    if settings.verbose:
        print(f"best restart {best + 1}/{len(seeds)}: objective {infos[best].objective:.6e}, "
              f"stability margin {margin_now:.3e}, total {time.perf_counter() - t0:.1f} s",
              flush=True)
    info = _summary(infos, best, margin_now, settings, len(x), (sx, sv), t0)
    return TrainingResult(priors=priors, means=means, covariances=covariances,
                          attractor=attractor, info=info)
