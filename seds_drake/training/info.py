"""What a SEDS fit reports: :class:`RestartInfo` per restart and :class:`TrainingInfo` in all.

Both are dataclasses with typed, documented fields; :func:`seds_drake.training.fit_seds`
returns a :class:`TrainingInfo` as ``TrainingResult.info`` and
:class:`~seds_drake.ds.seds.SEDS` keeps it as ``fit_info_``.  Model files store
it as JSON (:meth:`TrainingInfo.to_dict`) and read it back with
:meth:`TrainingInfo.from_dict`.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields

from seds_drake.core.jsonio import number, to_jsonable

__all__ = ["RestartInfo", "TrainingInfo"]


def _read(cls, data: dict, what: str) -> tuple[dict, dict]:
    """The fields of ``cls`` in ``data`` (None where missing) and the keys that are not fields.

    A model file written before a field existed lacks it; it reads back as None.
    """
    if not isinstance(data, dict):
        raise ValueError(f"{what} must be a JSON object, got {type(data).__name__}")
    names = [f.name for f in fields(cls) if f.name != "details"]
    values = {n: number(data.get(n)) for n in names}
    extra = {k: v for k, v in data.items() if k not in names and k != "details"}
    return values, extra


@dataclass
class RestartInfo:
    """How one restart of the fit went (on the data scaled to unit RMS).

    Attributes
    ----------
    seed : int
        Seed of its k-means -> EM initialisation.
    solver : str
        The solver(s) that trained it: ``"em"``, ``"em+snopt"`` (EM, then the
        Drake program warm-started from EM's result), ``"ipopt"``, ``"snopt"``
        or ``"nlopt"``.
    objective, initial_objective : float
        The objective at the result and at the solver's start, program units.
    mse, initial_mse : float
        Training-data velocity MSE (4.44) of the result and of the feasible
        start, data units.
    status : str
        ``"solved"`` (the solver's convergence test was met), ``"iteration
        limit"`` or ``"failed"``.
    solver_status : str
        The solver's own words.
    success : bool
        ``status == "solved"``.
    iterations : int or None
        Iterations (EM, plus SNOPT's major iterations where known); None
        where Drake does not report them (IPOPT, NLopt).
    evaluations : int
        Evaluations of the objective.
    kkt_error : float
        Largest entry of the gradient of the Lagrangian at the result,
        program units (:func:`~seds_drake.training.optimality.kkt_error`).
    time_s, time_solve_s : float
        Seconds of the whole restart and of its solver(s).
    constraint_violation : float
        Largest violation of the program's constraints (0: feasible).
    stability_margin : float
        ``max_k max eig(A_k + A_k^T)`` in program units, negative.
    fallback : str or None
        Why the result is not the solver's converged point, or None.
    details : dict
        Solver-specific numbers: for EM ``start``, ``m_steps``,
        ``rejected_over_relaxations``, ``relative_change``, ``tol``,
        ``time_objective_s``, ``time_m_step_s``; for the Drake program
        ``time_objective_s``, ``time_cost_callback_s``,
        ``time_constraints_s``, ``violation_before_repair``; for
        ``"em+snopt"`` also ``em`` (EM's own objective, KKT error,
        iterations and time) and ``finish_time_s``.
    """

    seed: int
    solver: str
    objective: float
    initial_objective: float
    mse: float
    initial_mse: float
    status: str
    solver_status: str
    success: bool
    iterations: int | None
    evaluations: int
    kkt_error: float
    time_s: float
    time_solve_s: float
    constraint_violation: float
    stability_margin: float
    fallback: str | None
    details: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """The fields as JSON types (``details`` nested)."""
        return to_jsonable(asdict(self), fallback=str)

    @classmethod
    def from_dict(cls, data: dict) -> RestartInfo:
        """Read :meth:`to_dict`'s output back.

        Missing fields read as None, unknown keys go into ``details``.
        """
        values, extra = _read(cls, data, "restart information")
        details = data.get("details") or {}
        if not isinstance(details, dict):
            raise ValueError("restart information 'details' must be a JSON object")
        return cls(**values, details={**extra, **details})


@dataclass
class TrainingInfo:
    """How a SEDS fit went: every restart and the best one's scores.

    Attributes
    ----------
    restarts : list of RestartInfo
        Every restart, in the order of their seeds.
    best_restart : int
        Index of the kept restart (the lowest objective).
    solver : str
        The solver(s) that trained the kept model (see :class:`RestartInfo`).
    objective_kind : str
        ``"likelihood"`` or ``"mse"``.
    objective : float
        The kept restart's objective, program units.
    status : str
        The kept restart's status.
    converged : bool
        ``status == "solved"``.
    kkt_error : float
        The kept restart's KKT error, program units.
    iterations : int or None
        The kept restart's iterations.
    mse, initial_mse : float
        Training velocity MSE of the kept model and of its feasible start, data units.
    stability_margin : float
        ``max_k max eig(A_k + A_k^T)`` of the returned model, data units (1/s).
    time_s : float
        Seconds of the whole fit.
    eigenvalue_bounds : (float, float) or None
        ``(alpha, beta)`` in data units squared, or None.
    n_points : int
        Training samples.
    scales : (float, float)
        ``(sx, sv)``, the RMS scales of positions and velocities
        (:func:`~seds_drake.training.fit.data_scales`).
    """

    restarts: list[RestartInfo]
    best_restart: int
    solver: str
    objective_kind: str
    objective: float
    status: str
    converged: bool
    kkt_error: float
    iterations: int | None
    mse: float
    initial_mse: float
    stability_margin: float
    time_s: float
    eigenvalue_bounds: tuple[float, float] | None
    n_points: int
    scales: tuple[float, float]

    @property
    def best(self) -> RestartInfo:
        """The kept restart."""
        return self.restarts[self.best_restart]

    def to_dict(self) -> dict:
        """The fields as JSON types, the form stored in model files."""
        return to_jsonable(asdict(self), fallback=str)

    @classmethod
    def from_dict(cls, data: dict) -> TrainingInfo:
        """Read :meth:`to_dict`'s output back (missing fields as None, unknown keys dropped).

        Raises ``ValueError`` when ``data`` or a restart is not a JSON object.
        """
        values, _ = _read(cls, data, "training information")
        if not isinstance(values["restarts"], list):
            raise ValueError("training information 'restarts' must be a list")
        values["restarts"] = [RestartInfo.from_dict(r) for r in values["restarts"]]
        for name in ("eigenvalue_bounds", "scales"):
            if values[name] is not None:
                values[name] = tuple(float(v) for v in values[name])
        return cls(**values)
