"""Drake's MathematicalProgram for the SEDS program: the NLP solvers, their options and status.

The math (objectives, constraint values, feasibility) comes from the other
modules of :mod:`seds_drake.training`; here it is bound to a program and
solved by IPOPT, SNOPT or NLopt, and the result made safe: a solver that
stops early or returns an infeasible point gives back the best feasible
iterate it evaluated (or a clipped repair, whose violation before the
repair is reported).  The solver names, their default tolerances and the
check of user options for all of :func:`seds_drake.training.fit_seds` are
here too; the default solver of the likelihood, ``"em"``, is
:mod:`seds_drake.training.em`.
"""

from __future__ import annotations

import time

import numpy as np

from seds_drake.training.bounds import (
    EigenvalueBounds,
    _clip_into_bounds,
    program_violation,
)
from seds_drake.training.em import DEFAULT_TOL as _EM_TOL
from seds_drake.training.objectives import _check_data, _Data, objective_function
from seds_drake.training.parameters import (
    DEFAULT_MARGIN,
    _offsets,
    block_size,
    model_stability_margin,
    unpack_parameters,
)

#: The NLP solvers of the Drake program below.
NLP_SOLVERS = ("ipopt", "snopt", "nlopt")
#: The solvers of :func:`seds_drake.training.fit_seds`: the constrained EM of
#: :mod:`seds_drake.training.em`, EM finished by SNOPT on the program, and the
#: NLP solvers from the feasible start.
SOLVERS = ("em", "em+snopt", *NLP_SOLVERS)
#: Solver of the likelihood when none is named (``seds-drake bench training``).
DEFAULT_SOLVER = "em"
#: Default tolerance per solver: EM's relative objective decrease, the NLP
#: solvers' optimality tolerance.
DEFAULT_TOLERANCES = {"em": _EM_TOL, "em+snopt": _EM_TOL, "ipopt": 1e-8, "snopt": 1e-8,
                      "nlopt": 1e-8}


def default_solver(objective: str) -> str:
    """:data:`DEFAULT_SOLVER` for the likelihood; IPOPT for the MSE, which EM does not optimise."""
    return DEFAULT_SOLVER if objective == "likelihood" else "ipopt"


def check_solver_options(solver: str, options: dict) -> None:
    """Raise ``ValueError`` now for options the solver would refuse after the feasible start.

    IPOPT and NLopt check names and value types when they start, so the
    options are tried on a one-variable program.  SNOPT accepts any name
    (it ignores unknown ones), and ``"em"`` takes no options.
    """
    if not options:
        return
    if solver == "em":
        raise ValueError(f"the em solver takes no solver_options, got {sorted(options)}")
    solver = "snopt" if solver == "em+snopt" else solver
    from pydrake.solvers import MathematicalProgram

    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(1)
    prog.AddQuadraticCost(np.eye(1), -np.ones(1), x)
    quiet = {"print_level": 0} if solver == "ipopt" and "print_level" in options else {}
    try:
        s, opts = _solver_and_options(solver, 1, 1e-8, 1, {**options, **quiet})
        s.Solve(prog, np.zeros(1), opts)
    except (RuntimeError, TypeError, ValueError) as err:
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise ValueError(f"invalid {solver} solver option(s) {sorted(options)}: {first}") from None


class _Tracker:
    """Cost wrapper: counts evaluations, logs progress, remembers the best feasible iterate."""

    def __init__(self, fun, check, verbose, label, log_every_s=2.0):
        self.fun = fun
        self.check = check  # theta -> max violation (<= 0 feasible)
        self.verbose = verbose
        self.label = label
        self.log_every_s = log_every_s
        self.n_eval = 0
        self.best_theta = None
        self.best_value = np.inf
        self.last_violation = np.nan
        self.t_objective = 0.0  # seconds in the numpy objective + gradient
        self.t0 = time.perf_counter()
        self.t_log = self.t0

    def offer(self, theta, value):
        viol = self.check(theta)
        self.last_violation = viol
        if viol <= 0 and value < self.best_value:
            self.best_value = value
            self.best_theta = np.array(theta, copy=True)
        return viol

    def __call__(self, theta):
        t = time.perf_counter()
        try:
            with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
                value, grad = self.fun(theta)
        except (np.linalg.LinAlgError, FloatingPointError, ValueError):
            value, grad = np.inf, None
        if not (np.isfinite(value) and grad is not None and np.all(np.isfinite(grad))):
            # A point where the objective overflows: the solvers cut the step back.
            value, grad = np.inf, np.zeros(np.size(theta))
        self.t_objective += time.perf_counter() - t
        self.n_eval += 1
        if np.isfinite(value):
            viol = self.offer(theta, value)
        else:
            viol = np.nan
        if self.verbose:
            now = time.perf_counter()
            if now - self.t_log >= self.log_every_s:
                self.t_log = now
                print(
                    f"  {self.label} eval {self.n_eval:5d}  objective {value: .6e}  "
                    f"violation {max(viol, 0.0):.2e}  best feasible {self.best_value: .6e}  "
                    f"{now - self.t0:6.1f} s",
                    flush=True,
                )
        return value, grad


def _is_identity_seed(z) -> bool:
    """True if the AutoDiff vector z carries the unit gradient seed d z_i / d z_j = delta_ij.

    Drake's solvers seed the variables bound to an evaluator this way; checking
    the first, middle and last entries costs O(n), whereas ``ExtractGradient``
    builds the n x n matrix, a large part of the wrapping cost.
    """
    n = z.size
    for i in {0, n // 2, n - 1}:
        g = z.flat[i].derivatives()
        if g.shape != (n,) or g[i] != 1.0 or np.count_nonzero(g) != 1:
            return False
    return True


def _autodiff_wrap(fun_vg, scalar: bool, assume_seed: bool = False):
    """Adapt ``theta -> (value, jacobian)`` to a MathematicalProgram callback.

    Drake calls it with AutoDiffXd arrays when it needs gradients; the value
    and Jacobian are computed in numpy and chained with the incoming
    gradient, which is much cheaper than evaluating them on AutoDiffXd
    scalars.  With ``assume_seed``
    the chain is skipped when the incoming gradient is the unit seed
    (checked by :func:`_is_identity_seed`), which is what the solvers pass.
    """
    from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff

    def f(z):
        if z.dtype == object:
            zv = ExtractValue(z).ravel()
            val, jac = fun_vg(zv)
            if assume_seed and _is_identity_seed(z):
                chained = np.atleast_2d(jac)
            else:
                chained = np.atleast_2d(jac) @ ExtractGradient(z)
            if scalar:
                return InitializeAutoDiff(np.array([val]), chained)[0, 0]
            return InitializeAutoDiff(np.asarray(val), chained).ravel()
        val, _ = fun_vg(np.asarray(z, dtype=float))
        return val if scalar else np.asarray(val)

    return f


def _solver_and_options(solver: str, max_iterations: int, tol: float, n_vars: int,
                        extra: dict | None = None):
    """The solver object and its options; ``extra`` overrides or adds options by name."""
    from pydrake.solvers import IpoptSolver, NloptSolver, SnoptSolver, SolverOptions

    opts = SolverOptions()
    if solver == "ipopt":
        s = IpoptSolver()
        values = {
            "max_iter": int(max_iterations),
            "tol": float(tol),
            "constr_viol_tol": 1e-9,
            # The default acceptable_* stop after 15 iterations at 1e-6 relative
            # progress; the L-BFGS iterates still improve the objective there.
            "acceptable_tol": float(tol),
            "acceptable_iter": 50,
            "print_level": 0,
            "mu_strategy": "adaptive",
            "limited_memory_max_history": 20,
            # Scale the L-BFGS start by s^T y / s^T s instead of the default
            # s^T y / y^T y: on this program the default's first steps are far
            # too long and the line search spends several trial points on each
            # (compare with seds-drake bench training --solvers ipopt).
            "limited_memory_initialization": "scalar2",
        }
    elif solver == "snopt":
        s = SnoptSolver()
        values = {
            "Major iterations limit": int(max_iterations),
            "Iterations limit": int(max(10000, 50 * max_iterations)),
            "Major optimality tolerance": float(max(tol, 1e-12)),
            "Major feasibility tolerance": 1e-9,
            # SNOPT's default limits (500) are below the number of free variables
            # of the larger programs (K = 35 in 3-D has 875).
            "Superbasics limit": int(n_vars + 1),
            "Reduced Hessian dimension": int(min(n_vars + 1, 200)),
            "Hessian updates": 20,
        }
    else:
        s = NloptSolver()
        values = {
            NloptSolver.AlgorithmName(): "LD_SLSQP",
            NloptSolver.MaxEvalName(): int(max_iterations),
            NloptSolver.XRelativeToleranceName(): float(tol),
            NloptSolver.ConstraintToleranceName(): 1e-9,
        }
    values.update(extra or {})
    sid = s.solver_id()
    for name, value in values.items():
        opts.SetOption(sid, name, value)
    return s, opts


# How each solver's return code ends a fit: solved (its convergence test was met)
# or stopped at the iteration limit; any other code is a failure.
_SOLVED = {"ipopt": {0, 4}, "snopt": {1}, "nlopt": {1, 2, 3, 4}}
_LIMIT = {"ipopt": {1}, "snopt": {31, 32}, "nlopt": {5, 6}}


def _status(solver: str, result) -> tuple[str, str]:
    """``("solved" | "iteration limit" | "failed", the solver's own words)``."""
    details = result.get_solver_details()
    if solver == "ipopt":
        code = int(details.status)
        convert = getattr(details, "ConvertStatusToString", None)
        text = f"ipopt status {code}" + (f" ({convert()})" if convert else "")
    elif solver == "snopt":
        code = int(details.info)
        text = f"snopt info {code}"
    else:
        code = int(details.status)
        text = f"nlopt status {code}"
    if code in _SOLVED[solver]:
        return "solved", text
    return ("iteration limit" if code in _LIMIT[solver] else "failed"), text


class _SplitCost:
    """The coupled cost of all K Gaussians, handed to the solver as K small bindings.

    Drake seeds every variable of a cost binding with a unit gradient (an
    n x n AutoDiff matrix per evaluation for one cost on all n variables).
    The solvers evaluate the program's visualization callback with the
    plain vector just before the costs, so the objective and its gradient
    are computed there once (:meth:`callback`); binding k, on Gaussian k's
    block alone, returns its slice of the gradient (and binding 0 the
    value).  A binding checks that its block is the one the cache was
    computed at, so a solver that skipped the callback would fail loudly
    instead of reading stale numbers.
    """

    def __init__(self, tracker, n_blocks: int, block: int):
        self.tracker = tracker
        self.block = block
        self.x = None
        self.value = np.nan
        self.grad = None
        self.n_blocks = n_blocks
        self.t_callback = 0.0

    def callback(self, x) -> None:
        t = time.perf_counter()
        x = np.asarray(x, dtype=float)
        if self.x is None or not np.array_equal(x, self.x):
            self.x = x.copy()
            self.value, self.grad = self.tracker(self.x)
        self.t_callback += time.perf_counter() - t

    def binding(self, k: int):
        from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff

        sl = slice(k * self.block, (k + 1) * self.block)

        def f(z):
            zv = ExtractValue(z).ravel() if z.dtype == object else np.asarray(z, dtype=float)
            if self.x is None or not np.array_equal(zv, self.x[sl]):
                raise RuntimeError("internal error: a cost was evaluated without the "
                                   "solver's callback (stale objective cache)")
            value = self.value if k == 0 else 0.0
            if z.dtype != object:
                return value
            g = self.grad[sl][None, :]
            if not _is_identity_seed(z):
                g = g @ ExtractGradient(z)
            return InitializeAutoDiff(np.array([value]), g)[0, 0]

        return f


def _eigenvalue_bounds_evaluator(k: int, d: int):
    """All K Gaussians' eigenvalue bounds (4.33)-(4.34) as one evaluator, and its sparsity.

    Bound to the K vech(B_k) blocks in order; row k d + i is eigenvalue i of
    B_k B_k^T and depends on block k only, which the gradient sparsity
    pattern tells the solver.
    """
    from seds_drake.training.bounds import _eig_bound_values_batch

    t = d * (d + 1) // 2

    def values_and_jacobian(vb):
        try:
            with np.errstate(over="ignore", invalid="ignore"):
                lam, jac = _eig_bound_values_batch(vb.reshape(k, t), d)  # (K, d), (K, d, t)
        except np.linalg.LinAlgError:
            lam = None
        if lam is None or not (np.all(np.isfinite(lam)) and np.all(np.isfinite(jac))):
            # A trial point where B B^T overflows (the cost is +inf there too):
            # outside the upper bound, so the solvers cut their step back.
            return np.full(k * d, np.inf), np.zeros((k * d, k * t))
        full = np.zeros((k * d, k * t))
        for i in range(k):
            full[i * d:(i + 1) * d, i * t:(i + 1) * t] = jac[i]
        return lam.ravel(), full

    pattern = [(i * d + r, i * t + c) for i in range(k) for r in range(d) for c in range(t)]
    return values_and_jacobian, pattern


def solve_program(
    theta0: np.ndarray,
    xi: np.ndarray,
    xi_dot: np.ndarray,
    n_components: int,
    *,
    objective: str = "likelihood",
    eigenvalue_bounds: EigenvalueBounds | tuple[float, float] | None = None,
    solver: str = "ipopt",
    max_iterations: int = 1000,
    tol: float = 1e-8,
    margin: float = DEFAULT_MARGIN,
    solver_options: dict | None = None,
    verbose: bool = False,
    label: str = "",
) -> tuple[np.ndarray, dict]:
    """Solve (4.17), optionally with (4.33)-(4.34), from a feasible ``theta0``; never infeasible.

    The cost couples all variables (the log-sum-exp over the Gaussians); it
    is computed once per point in the program's callback and handed to the
    solver as one small binding per Gaussian (:class:`_SplitCost`).  The
    eigenvalue bounds of all Gaussians are one evaluator with a block
    sparsity pattern.  A trial point where the objective overflows (a
    log-stored diagonal far out) gets the value +inf, and the solvers cut
    their step back.

    Parameters
    ----------
    theta0 : array of shape (K * block_size(d),), feasible
    xi, xi_dot : arrays of shape (N, d), attractor at the origin
    n_components : int
    objective : {"likelihood", "mse"}
    eigenvalue_bounds : EigenvalueBounds, (alpha, beta) or None
    solver : {"ipopt", "snopt", "nlopt"}
    max_iterations, tol : solver limits (see :func:`seds_drake.training.fit_seds`)
    margin : float
        Stability margin of the parameterisation.
    solver_options : dict or None
        Solver options by name, overriding the defaults of this module.
    verbose : bool
        Print a periodic log of objective and constraint violation.
    label : str
        Prefix of the log lines.

    Returns
    -------
    theta : array of shape (K * block_size(d),), feasible
    info : dict with objective, initial_objective, status ("solved",
        "iteration limit" or "failed"), solver_status (the solver's own
        code), success, iterations (None: Drake does not report them),
        evaluations, time_s, time_objective_s, time_cost_callback_s,
        time_constraints_s, constraint_violation, violation_before_repair (of the solver's
        result, when it was outside the bounds and repaired, else None),
        stability_margin, fallback.
    """
    from pydrake.solvers import MathematicalProgram

    xi, xi_dot = _check_data(xi, xi_dot)
    d = xi.shape[1]
    k = int(n_components)
    p = block_size(d)
    o = _offsets(d)
    obj = objective_function(objective)
    bounds = EigenvalueBounds.coerce(eigenvalue_bounds)
    data = _Data(xi, xi_dot)

    def fun(th):
        return obj(th, xi, xi_dot, k, margin, _data=data)

    def violation(th):
        return program_violation(th, k, d, margin, bounds)

    tracker = _Tracker(fun, violation, verbose, label)
    v0, _ = tracker(theta0)
    if tracker.best_theta is None:
        raise ValueError("the initial point is not feasible")

    prog = MathematicalProgram()
    z = prog.NewContinuousVariables(k * p, "theta")
    split = _SplitCost(tracker, k, p)
    prog.AddVisualizationCallback(split.callback, z)
    for i in range(k):
        prog.AddCost(split.binding(i), z[i * p:(i + 1) * p])
    blocks = z.reshape(k, p)
    t_constraints = [0.0]
    if bounds is not None:
        lo, hi = bounds.program_limits(d)
        evaluate, pattern = _eigenvalue_bounds_evaluator(k, d)
        wrapped = _autodiff_wrap(evaluate, scalar=False)

        def constraint(zz):
            t = time.perf_counter()
            out = wrapped(zz)
            t_constraints[0] += time.perf_counter() - t
            return out

        binding = prog.AddConstraint(constraint, np.tile(lo, k), np.tile(hi, k),
                                     blocks[:, o["B"]].ravel())
        binding.evaluator().SetGradientSparsityPattern(pattern)
    theta_start = np.asarray(theta0, dtype=float)
    prog.SetInitialGuess(z, theta_start)
    s, opts = _solver_and_options(solver, max_iterations, tol, k * p, solver_options)
    t0 = time.perf_counter()
    try:
        result = s.Solve(prog, theta_start, opts)
    except RuntimeError as err:  # an evaluation the solver could not recover from
        result, crash = None, str(err).strip().splitlines()[0] if str(err).strip() else "error"
    elapsed = time.perf_counter() - t0
    if result is None:
        status, detail = "failed", f"{solver} stopped by an error: {crash}"
        theta = np.full(k * p, np.nan)
    else:
        status, detail = _status(solver, result)
        theta = np.asarray(result.GetSolution(z), dtype=float)
    ok = status == "solved"
    value, viol = np.inf, np.inf
    if np.all(np.isfinite(theta)):
        try:
            value, _ = fun(theta)
            viol = violation(theta)
        except (ValueError, np.linalg.LinAlgError):
            value, viol = np.inf, np.inf
    feasible = bool(np.isfinite(value) and viol <= 0)
    fallback = None
    before_repair = None
    if not feasible:
        fallback = (
            f"solver result infeasible (violation {viol:.3g}); best feasible iterate returned"
        )
        repaired = _clip_into_bounds(theta, k, d, bounds) if np.isfinite(value) else None
        if repaired is not None:
            # An interior-point iterate stopped early is typically just outside
            # the eigenvalue bounds; clipping Sigma_xx's eigenvalues into them
            # is a feasible point close to it.
            rv = fun(repaired)[0]
            if violation(repaired) <= 0 and rv < tracker.best_value:
                tracker.best_theta, tracker.best_value = repaired, rv
                before_repair = float(viol)
                fallback = (
                    f"solver result infeasible (violation {viol:.3g}); its Sigma_xx "
                    "eigenvalues clipped into the bounds"
                )
    elif not ok:
        fallback = "solver stopped early; best of its result and the feasible iterates returned"
    if not feasible or tracker.best_value < value:
        # A feasible iterate seen on the way (at worst the initial point) is better.
        theta, value = tracker.best_theta, tracker.best_value
        viol = violation(theta)
    u = unpack_parameters(theta, k, d, margin)
    info = {
        "objective": float(value),
        "initial_objective": float(v0),
        "status": status,
        "solver_status": detail,
        "success": ok,
        "iterations": None,
        "evaluations": tracker.n_eval,
        "time_s": elapsed,
        # Where the solve time went: numpy objective + gradient, the whole cost
        # callback (adds the feasibility check), the constraint evaluator; the
        # rest is the solver itself and Drake's AutoDiff marshalling.
        "time_objective_s": tracker.t_objective,
        "time_cost_callback_s": split.t_callback,
        "time_constraints_s": t_constraints[0],
        "constraint_violation": float(max(viol, 0.0)),
        "violation_before_repair": before_repair,
        "stability_margin": model_stability_margin(u.A),
        "fallback": fallback,
    }
    return theta, info
