"""The closed-loop reaching diagram: learned motion generator -> elastic arm (thesis Fig. 4.1).

::

    target_position ────────────┐
    target_orientation ─┐       │
                        ▼       ▼
    TcpPose ─► (QuatDSSystem) SedsSystem ─► RampUpScaler ─► JacobianReferenceMapper
       ▲                                       NullSpacePD ─►│    ▲ q'', q''' from
       │                            joint references ≤ order ▼    LinkDerivativeEstimator
    MultibodyPlant ◄─ spring torque ─ PythonElasticDrive ◄─ u ─ EspController (1 kHz)
       ▲        ▲
       │        └── LinkFriction (optional, unmodelled)
    external_wrench ── HandWrench

Exported input ports: ``target_position`` (3, m, world), ``target_orientation``
(4, w x y z, only with ``orientation=True``) and ``external_wrench`` (6,
[torque; force] in world at the TCP).  Every reference and state is logged.

The controller chain is sampled: the EspController holds its torque for one
``control_period`` (1 ms by default, like a real-time robot controller), so
SEDS, the ramp-up, the mapper, the null-space PD and the link-derivative
estimator are evaluated once per tick, not at every integrator stage.

Reference orders: ``reference_orders`` = 1 gives the controller only the
joint velocity reference (thesis 5.3.2), 2 adds acceleration, 3 jerk (5.3.3),
4 snap (our extension).  Orders that do not reach the controller are still
computed up to jerk and logged, so tracking errors can be compared (Fig. 5.9).

The package's modules: :mod:`~seds_drake.diagrams.reaching.config` (the
run's :class:`ReachingConfig` and :class:`Event`),
:mod:`~seds_drake.diagrams.reaching.parameters` (the parameters they come to
for an arm), :mod:`~seds_drake.diagrams.reaching.build` (the wiring,
:class:`ReachingDiagram`), :mod:`~seds_drake.diagrams.reaching.simulate`
(:class:`ReachingSimulation`, :func:`simulate_reaching`),
:mod:`~seds_drake.diagrams.reaching.signals` (the logged signals) and
:mod:`~seds_drake.diagrams.reaching.variants` (the typed ``controller`` and
``drive`` switches).  Every public name is importable from the package itself.
"""

from seds_drake.diagrams.reaching.build import (
    ReachingDiagram,
    build_reaching_diagram,
    reaching_controller,
)
from seds_drake.diagrams.reaching.config import (
    INTEGRATORS,
    LINK_DAMPINGS,
    MAX_JOINT_SPEED_RAD_S,
    ORDER_NAMES,
    SPRINGS,
    Event,
    ObstacleSpec,
    ReachingConfig,
    default_simulator_config,
)
from seds_drake.diagrams.reaching.parameters import (
    joint_speed_limits,
    joint_springs,
    link_damping,
    null_space_gains,
    reaching_parameters,
    torque_limits,
)
from seds_drake.diagrams.reaching.signals import logged_signals, tick_signals
from seds_drake.diagrams.reaching.simulate import (
    ReachingDiverged,
    ReachingRun,
    ReachingSimulation,
    simulate_reaching,
)
from seds_drake.diagrams.reaching.variants import (
    CONTROLLERS,
    DRIVES,
    ConfigVariant,
    FastController,
    ModularController,
    PythonDrive,
    SymbolicDrive,
)

__all__ = [
    "CONTROLLERS",
    "ConfigVariant",
    "DRIVES",
    "INTEGRATORS",
    "LINK_DAMPINGS",
    "MAX_JOINT_SPEED_RAD_S",
    "ORDER_NAMES",
    "SPRINGS",
    "Event",
    "FastController",
    "ModularController",
    "PythonDrive",
    "ObstacleSpec",
    "ReachingConfig",
    "ReachingDiagram",
    "ReachingDiverged",
    "ReachingRun",
    "ReachingSimulation",
    "SymbolicDrive",
    "build_reaching_diagram",
    "default_simulator_config",
    "joint_speed_limits",
    "joint_springs",
    "link_damping",
    "logged_signals",
    "null_space_gains",
    "reaching_controller",
    "reaching_parameters",
    "simulate_reaching",
    "tick_signals",
    "torque_limits",
]
