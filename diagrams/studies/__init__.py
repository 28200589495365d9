"""Studies over many closed-loop runs: reaching from random starts, steady-state error vs scale,
the overshoot table, and any list of scenarios.

Each run of a study is an independent task of :func:`seds_drake.studies.parallel.run_tasks`,
so a study runs in this process, on ``n_jobs`` joblib workers or on a Dask
cluster (``scheduler``), shows a progress bar over its runs (``progress``)
and, with ``out``, appends every finished run to a JSON-lines results file
that a rerun resumes from (:mod:`seds_drake.studies.run_log`).  A run's key holds
everything its result depends on: a digest of the model(s), the whole
:class:`~seds_drake.diagrams.reaching.ReachingConfig` or
:class:`~seds_drake.diagrams.scenarios.Scenario`, the duration and, for a
random start, the seed and the run's index.

Drake diagrams do not pickle, so a task carries the model as the bytes of
its model file (:mod:`.model_file`) and the configuration as a dataclass; each
run builds its own diagram.  One module per study:

- :mod:`.random_starts`: :func:`random_start_study` (typed records in
  :mod:`seds_drake.studies.random_start_records`);
- :mod:`.scenario_batch`: :func:`run_scenarios`;
- :mod:`.steady_state`: :func:`steady_state_study`;
- :mod:`.overshoot`: :func:`overshoot_study`.

Their text tables are in :mod:`seds_drake.reporting.study_tables`.  Run the
studies with ``seds-drake random-starts``, ``seds-drake steady-state``,
``seds-drake scenario`` and ``seds-drake study overshoot``.
"""

from seds_drake.diagrams.studies.model_file import ModelFile, load_model, model_digest
from seds_drake.diagrams.studies.overshoot import (
    OVERSHOOT_BASE,
    OVERSHOOT_CASES,
    OVERSHOOT_SCENARIOS,
    overshoot_run,
    overshoot_study,
)
from seds_drake.diagrams.studies.random_start_signals import save_run_signals
from seds_drake.diagrams.studies.random_starts import (
    AT_LIMIT_RAD,
    MAX_START_DRAWS,
    RANDOM_START_JOINT_LIMIT_WEIGHT_FLOOR,
    RANDOM_START_JOINT_SPEED_FRACTION,
    RANDOM_START_MAX_SPEED_M_S,
    RANDOM_START_NULL_SPACE_MAX_SPEED_RAD_S,
    RANDOM_START_OBSTACLE_SPEED_M_S,
    RANDOM_START_STATUSES,
    RANDOM_START_TEMPERATURE,
    RANDOM_START_TOLERANCE_M,
    START_MARGIN_M,
    STOPPED_BY_LIMIT,
    StartBox,
    StartBoxWarning,
    demonstration_start_offsets,
    demonstrations_top_speed,
    random_start_offsets,
    random_start_rng,
    random_start_run,
    random_start_study,
    start_box,
    summarize_random_starts,
)
from seds_drake.diagrams.studies.scenario_batch import run_scenarios, scenario_run
from seds_drake.diagrams.studies.steady_state import STEADY_STATE_FRICTION, steady_state_study

from seds_drake.reporting.study_tables import format_overshoot, format_steady_state
from seds_drake.studies.random_start_records import RandomStartRun, RandomStartSummary

__all__ = [
    "AT_LIMIT_RAD",
    "MAX_START_DRAWS",
    "OVERSHOOT_BASE",
    "OVERSHOOT_CASES",
    "OVERSHOOT_SCENARIOS",
    "RANDOM_START_JOINT_SPEED_FRACTION",
    "RANDOM_START_MAX_SPEED_M_S",
    "RANDOM_START_NULL_SPACE_MAX_SPEED_RAD_S",
    "RANDOM_START_JOINT_LIMIT_WEIGHT_FLOOR",
    "RANDOM_START_OBSTACLE_SPEED_M_S",
    "RANDOM_START_STATUSES",
    "RANDOM_START_TEMPERATURE",
    "RANDOM_START_TOLERANCE_M",
    "STEADY_STATE_FRICTION",
    "START_MARGIN_M",
    "STOPPED_BY_LIMIT",
    "StartBox",
    "StartBoxWarning",
    "ModelFile",
    "RandomStartRun",
    "RandomStartSummary",
    "demonstration_start_offsets",
    "demonstrations_top_speed",
    "format_overshoot",
    "format_steady_state",
    "load_model",
    "model_digest",
    "overshoot_run",
    "overshoot_study",
    "random_start_offsets",
    "random_start_rng",
    "random_start_run",
    "random_start_study",
    "run_scenarios",
    "save_run_signals",
    "scenario_run",
    "start_box",
    "steady_state_study",
    "summarize_random_starts",
]
