"""Training: the SEDS program (4.17), by constrained EM or a MathematicalProgram; QuatDS's fit.

Modules, bottom up:

* :mod:`~seds_drake.training.parameters` — the decision vector (stable A_k
  and SPD covariances by construction), packing and unpacking;
* :mod:`~seds_drake.training.objectives` — likelihood (4.17a) and velocity
  MSE with analytic gradients;
* :mod:`~seds_drake.training.bounds` — :class:`EigenvalueBounds`, the
  eigenvalue bounds (4.33)-(4.37) of the position covariances;
* :mod:`~seds_drake.training.regression` — the stable regressions of the
  A_k (4.6b);
* :mod:`~seds_drake.training.initialisation` — the feasible start (4.1.2);
* :mod:`~seds_drake.training.em` — the constrained EM, the default solver of
  the likelihood;
* :mod:`~seds_drake.training.solve` — the MathematicalProgram, the NLP
  solvers and their options;
* :mod:`~seds_drake.training.optimality` — the KKT error of a result;
* :mod:`~seds_drake.training.info` — :class:`TrainingInfo` and
  :class:`RestartInfo`, what a fit reports;
* :mod:`~seds_drake.training.fit` — :class:`FitSettings`, the restarts and
  :func:`fit_seds`;
* :mod:`~seds_drake.training.quatds` — ``fit_quatds``, the fit of
  :class:`~seds_drake.ds.quatds.QuatDS` (imported from there, not here, as it
  needs the QuatDS model module).
"""

from __future__ import annotations

from seds_drake.training.bounds import (
    BETA_OVER_ALPHA,
    EigenvalueBounds,
    eigenvalue_bound_constraint,
)
from seds_drake.training.em import Mixture, solve_em
from seds_drake.training.fit import FitSettings, TrainingResult, data_scales, fit_seds
from seds_drake.training.info import RestartInfo, TrainingInfo
from seds_drake.training.initialisation import feasible_start, initial_theta, make_feasible
from seds_drake.training.objectives import OBJECTIVES, likelihood_objective, mse_objective
from seds_drake.training.optimality import kkt_error
from seds_drake.training.parameters import (
    DEFAULT_MARGIN,
    Unpacked,
    block_size,
    model_stability_margin,
    pack_parameters,
    stable_matrix,
    unpack_parameters,
)
from seds_drake.training.regression import fit_stable_regressions, project_stable
from seds_drake.training.solve import DEFAULT_SOLVER, SOLVERS, solve_program

__all__ = [
    "BETA_OVER_ALPHA",
    "DEFAULT_MARGIN",
    "DEFAULT_SOLVER",
    "OBJECTIVES",
    "SOLVERS",
    "EigenvalueBounds",
    "FitSettings",
    "Mixture",
    "RestartInfo",
    "TrainingInfo",
    "TrainingResult",
    "Unpacked",
    "block_size",
    "data_scales",
    "eigenvalue_bound_constraint",
    "feasible_start",
    "fit_seds",
    "fit_stable_regressions",
    "initial_theta",
    "kkt_error",
    "likelihood_objective",
    "make_feasible",
    "model_stability_margin",
    "mse_objective",
    "pack_parameters",
    "project_stable",
    "solve_em",
    "solve_program",
    "stable_matrix",
    "unpack_parameters",
]
