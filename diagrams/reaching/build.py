"""The reaching diagram's wiring: the drive, the fast or modular controller chain, the loggers.

:func:`build_reaching_diagram` derives the run's
:class:`~seds_drake.control.reaching_parameters.ReachingParameters` once and
wires the systems from it; :class:`ReachingDiagram` hands the parts a run
needs over as typed attributes.  The picture is in :mod:`seds_drake.diagrams.reaching`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder, InputPort
from pydrake.systems.primitives import (
    Adder,
    ConstantVectorSource,
    DiscreteTimeDelay,
    LogVectorOutput,
    Multiplexer,
    ZeroOrderHold,
)
from seds_drake.diagrams.arm import ArmPlant, add_arm_plant, make_arm_plant
from seds_drake.diagrams.obstacles import add_obstacles
from seds_drake.diagrams.reaching.config import ORDER_NAMES, ReachingConfig
from seds_drake.diagrams.reaching.parameters import joint_limit_weight_floor, reaching_parameters
from seds_drake.diagrams.reaching.variants import SymbolicDrive
from seds_drake.systems.elastic_drive import AddSymbolicElasticDrive
from seds_drake.systems.elastic_joints import AddPythonElasticDrive
from seds_drake.systems.esp_controller import AddEspController
from seds_drake.systems.hand_wrench import AddHandWrench
from seds_drake.systems.jacobian_reference_mapper import AddJacobianReferenceMapper
from seds_drake.systems.joint_speed_limiter import AddJointSpeedLimiter
from seds_drake.systems.joint_stops import AddJointStops, JointStops
from seds_drake.systems.link_clearance import AddLinkClearance
from seds_drake.systems.link_derivatives import LinkDerivativeEstimator
from seds_drake.systems.link_friction import AddLinkFriction
from seds_drake.systems.null_space_pd import AddNullSpacePD
from seds_drake.systems.obstacle_modulation import AddObstacleModulationSystem
from seds_drake.systems.quatds_system import AddQuatDSSystem
from seds_drake.systems.ramp_up_scaler import AddRampUpScaler
from seds_drake.systems.reaching_controller_system import (
    AddReachingController,
    ReachingControllerParts,
)
from seds_drake.systems.seds_system import AddSedsSystem
from seds_drake.systems.tcp_pose import AddTcpPose

from seds_drake.control.reaching_controller import ReachingController
from seds_drake.control.reaching_parameters import ReachingParameters
from seds_drake.core.units import require_metres
from seds_drake.core.validation import require_stable_model
from seds_drake.ds.tempered import tempered


@dataclass
class ReachingDiagram:
    """A built reaching diagram and typed handles to the parts a run sets or reads.

    Attributes
    ----------
    diagram : Diagram
    config : ReachingConfig
    arm : ArmPlant
    parameters : ReachingParameters
        What ``config`` came to for ``arm`` (derived once, read by every part).
    drive : SymbolicElasticDriveParts or PythonElasticDrive
        The motor side (``set_motor_state``, ``equilibrium_motor_position``,
        ``springs``, the ``motor_torque`` input).
    controller : ReachingControllerParts or None
        The fast chain's tick (None in the modular chain).
    esp_controller : EspController or None
        The modular chain's ESP controller (None in the fast chain).
    actuation_delay : System or None
        The torque's delay (None without ``actuation_delay_ticks``).
    visualizer : MeshcatVisualizer or None
    systems : dict of name -> System
        Every part by name, to look at (the run loop uses the attributes).
    loggers : dict of signal name -> VectorLogSink
    """

    diagram: Diagram
    config: ReachingConfig
    arm: ArmPlant
    parameters: ReachingParameters
    drive: Any
    controller: ReachingControllerParts | None = None
    esp_controller: Any = None
    actuation_delay: Any = None
    visualizer: Any = None
    systems: dict[str, Any] = field(default_factory=dict)
    loggers: dict[str, Any] = field(default_factory=dict)

    def input_port(self, name: str) -> InputPort:
        return self.diagram.GetInputPort(name)

    @property
    def torque_source(self):
        """The system whose ``motor_torque`` output commands the motors."""
        return self.controller if self.controller is not None else self.esp_controller


def build_reaching_diagram(
    config: ReachingConfig, seds, quatds=None, meshcat=None, log: bool = True
) -> ReachingDiagram:
    """Wire the motion generator(s), the control stack and the elastic arm (module docstring).

    Parameters
    ----------
    config : ReachingConfig
    seds : SEDS
        The position motion generator, in xi = x - x* coordinates (d = 3),
        evaluated with ``config.temperature`` when that is set.
    quatds : QuatDS, optional
        The orientation motion generator; needed when ``config.orientation``.
    meshcat : pydrake.geometry.Meshcat, optional
        Adds a MeshcatVisualizer when given.
    log : bool
        Add the loggers (off only for pictures of the wiring).
    """
    config.validate()
    require_stable_model(seds, "the SEDS model")
    if getattr(seds, "n_features_in_", None) != 3:
        raise ValueError("the position motion generator must be a fitted 3-D SEDS model")
    require_metres(seds, "the arm")
    seds = tempered(seds, config.temperature)  # the model itself unless config.temperature
    if config.orientation:
        if quatds is None:
            raise ValueError("config.orientation is set but no QuatDS model was given")
        require_stable_model(quatds, "the QuatDS model")
    builder = DiagramBuilder()
    arm = add_arm_plant(builder, n_dof=config.n_dof)
    plant = arm.plant
    parameters = reaching_parameters(config, arm)
    systems: dict[str, Any] = {"plant": plant}
    if parameters.obstacles is not None:
        # In the scene (Meshcat shows them) with the links' collision geometry.
        systems["obstacles"] = add_obstacles(arm, parameters.obstacles)
    drive = _add_drive(builder, arm, config, parameters, systems)
    if config.fast:
        logged = _add_fast_chain(
            builder, arm, config, parameters, seds, quatds, drive, log, systems
        )
    else:
        logged = _add_modular_chain(builder, arm, config, parameters, seds, quatds, drive, systems)
    wrench = AddHandWrench(builder, plant, arm.tcp_frame)
    builder.ExportInput(wrench.get_wrench_input_port(), "external_wrench")
    systems["hand_wrench"] = wrench
    if meshcat is not None:
        from pydrake.geometry import MeshcatVisualizer

        systems["visualizer"] = MeshcatVisualizer.AddToBuilder(builder, arm.scene_graph, meshcat)
    loggers = {}
    # The fast loop records its signal row at every tick itself (no logger events) and
    # keeps every log_period's worth afterwards (_tick_signals).
    for name, port in logged.items() if log else ():
        logger = LogVectorOutput(port, builder, config.log_period)
        logger.set_name(f"log_{name}")
        loggers[name] = logger
    diagram = builder.Build()
    diagram.set_name("reaching")
    return ReachingDiagram(
        diagram=diagram,
        config=config,
        arm=arm,
        parameters=parameters,
        drive=drive,
        controller=systems.get("reaching_controller"),
        esp_controller=systems.get("esp_controller"),
        actuation_delay=systems.get("actuation_delay"),
        visualizer=systems.get("visualizer"),
        systems=systems,
        loggers=loggers,
    )




def _add_drive(builder, arm, config, parameters, systems):
    """The motors, springs, stops and friction: SymbolicElasticDrive or the Python reference."""
    plant = arm.plant
    n = arm.n_dof
    if isinstance(config.drive, SymbolicDrive):
        # The fast controller's tick clips its torque to these limits itself (and flags
        # it), so its drive takes them through unchanged: a PassThrough is evaluated only
        # when the torque changes, a Saturation at every integrator stage.
        model = parameters.drive_model(torque_limits=not config.fast)
        drive = AddSymbolicElasticDrive(builder, arm, model)
        systems["elastic_joints"] = drive
        return drive
    joints = AddPythonElasticDrive(
        builder,
        arm,
        springs=parameters.springs,
        motor_inertia=parameters.motor_inertia,
        torque_limits=parameters.torque_limits,
    )
    systems["elastic_joints"] = joints
    link_forces = []
    friction = parameters.link_friction
    if friction is not None:
        systems["link_friction"] = AddLinkFriction(
            builder, arm, friction.viscous, friction.coulomb, connect=False
        )
        link_forces.append(systems["link_friction"].get_generalized_force_output_port())
    stops = parameters.joint_stops
    if stops is not None:
        systems["joint_stops"] = AddJointStops(
            builder, arm, JointStops(stops.lower, stops.upper, stops.stiffness, stops.damping)
        )
        link_forces.append(systems["joint_stops"].get_generalized_force_output_port())
    if link_forces:
        total = link_forces[0]
        if len(link_forces) > 1:
            adder = builder.AddNamedSystem("link_forces", Adder(len(link_forces), n))
            for i, port in enumerate(link_forces):
                builder.Connect(port, adder.get_input_port(i))
            total = adder.get_output_port()
        builder.Connect(total, plant.get_applied_generalized_force_input_port())
    return joints


def reaching_controller(config: ReachingConfig, seds, quatds=None, arm: ArmPlant | None = None):
    """The :class:`~seds_drake.control.reaching_controller.ReachingController` a config describes.

    The same control chain as the modular diagram, as one object with a
    ``step(t, q, v, theta, theta_dot, target[, target_orientation]) -> u``
    method; ``arm`` defaults to a standalone plant of ``config.n_dof`` joints.
    """
    config.validate()
    if config.esp_mode != "velocity":
        raise ValueError(
            "the fast controller runs the thesis's velocity mode; tracking mode needs an "
            "integrated joint position reference (use controller='modular' and connect one)"
        )
    if arm is None:
        arm, _ = make_arm_plant(config.n_dof)
    return _controller(arm, reaching_parameters(config, arm), seds, quatds)


def _controller(arm, parameters: ReachingParameters, seds, quatds) -> ReachingController:
    settings = parameters.controller_settings()
    return ReachingController(arm.plant, arm.tcp_frame, seds, quatds, settings=settings)


def _delay_torque(builder, config, torque_port, drive, systems) -> None:
    """Put ``config.actuation_delay_ticks`` control ticks between a controller and the motors.

    The delay samples at the controller's own ticks, and at tick k both update
    from the same state: a zero-order hold therefore passes on the torque of
    tick k - 1 during tick k (one tick of delay), and a DiscreteTimeDelay of
    m - 1 steps behind it the torque of tick k - m.  :func:`simulate_reaching`
    fills the buffer with the torque that holds the start posture.
    """
    ticks = config.actuation_delay_ticks
    if ticks == 0:
        return
    motor_input = drive.get_motor_torque_input_port()
    builder.Disconnect(torque_port, motor_input)
    n, period = motor_input.size(), config.control_period
    delay = builder.AddNamedSystem(
        "actuation_delay",
        ZeroOrderHold(period, n) if ticks == 1 else DiscreteTimeDelay(period, ticks - 1, n),
    )
    builder.Connect(torque_port, delay.get_input_port())
    builder.Connect(delay.get_output_port(), motor_input)
    systems["actuation_delay"] = delay




def _add_fast_chain(builder, arm, config, parameters, seds, quatds, drive, record, systems):
    """The whole chain in one compiled call per tick, which records its signal rows."""
    controller = _controller(arm, parameters, seds, quatds if config.orientation else None)
    system = AddReachingController(
        builder, arm, drive, controller, config.control_period, record=record
    )
    _delay_torque(builder, config, system.get_motor_torque_output_port(), drive, systems)
    builder.ExportInput(system.get_target_position_input_port(), "target_position")
    if config.orientation:
        builder.ExportInput(system.get_target_orientation_input_port(), "target_orientation")
    systems["reaching_controller"] = system
    return {}




def _add_modular_chain(builder, arm, config, parameters, seds, quatds, drive, systems):
    """One LeafSystem per module of the thesis's chain (the package docstring's picture)."""
    plant = arm.plant
    springs = parameters.springs
    esp = AddEspController(
        builder,
        arm,
        drive,
        mode=config.esp_mode,
        control_period=config.control_period,
        torque_limits=parameters.torque_limits,
        damping=parameters.damping,
    )
    _delay_torque(builder, config, esp.get_motor_torque_output_port(), drive, systems)
    estimator = builder.AddNamedSystem("link_derivatives", LinkDerivativeEstimator(plant, springs))
    builder.Connect(plant.get_state_output_port(), estimator.get_link_state_input_port())
    builder.Connect(drive.get_motor_state_output_port(), estimator.get_motor_state_input_port())
    tcp = AddTcpPose(builder, plant, arm.tcp_frame)

    computed_orders = max(3, config.reference_orders)
    if parameters.obstacles is None:
        seds_sys = AddSedsSystem(
            builder,
            seds,
            scale=config.scale,
            max_order=computed_orders,
            name="seds",
            max_speed=config.max_speed,
            max_acceleration=config.max_acceleration,
            max_jerk=config.max_jerk,
        )
    else:  # the flow modulated around the obstacles (the fast tick's obstacle branch)
        seds_sys = AddObstacleModulationSystem(
            builder,
            seds,
            parameters.obstacles,
            name="seds",
            scale=config.scale,
            max_order=computed_orders,
            max_speed=config.max_speed,
            surface_speed=config.obstacle_speed,
        )
    builder.Connect(tcp.get_tcp_position_output_port(), seds_sys.get_position_input_port())
    builder.ExportInput(seds_sys.get_target_position_input_port(), "target_position")
    cartesian = [seds_sys.GetOutputPort(name) for name in ORDER_NAMES[:computed_orders]]
    systems.update(
        {
            "esp_controller": esp,
            "link_derivatives": estimator,
            "tcp_pose": tcp,
            "seds": seds_sys,
        }
    )
    task = "position"
    if config.orientation:
        quat_sys = AddQuatDSSystem(builder, quatds, frame="world")
        builder.Connect(tcp.get_tcp_orientation_output_port(), quat_sys.GetInputPort("orientation"))
        builder.ExportInput(quat_sys.GetInputPort("target_orientation"), "target_orientation")
        systems["quatds"] = quat_sys
        # Spatial order [angular; translational]; QuatDS gives no higher derivatives.
        zeros3 = builder.AddNamedSystem("zero_angular", ConstantVectorSource(np.zeros(3)))
        stacked = []
        for k, port in enumerate(cartesian):
            mux = builder.AddNamedSystem(f"pose_{ORDER_NAMES[k]}", Multiplexer([3, 3]))
            angular = (
                quat_sys.GetOutputPort("angular_velocity") if k == 0 else zeros3.get_output_port()
            )
            builder.Connect(angular, mux.get_input_port(0))
            builder.Connect(port, mux.get_input_port(1))
            stacked.append(mux.get_output_port())
        cartesian = stacked
        task = "pose"
    size = 6 if task == "pose" else 3
    if config.ramp_up:
        ramp = AddRampUpScaler(builder, size, n_orders=computed_orders, sources=cartesian)
        cartesian = [ramp.GetOutputPort(name) for name in ORDER_NAMES[:computed_orders]]
        systems["ramp_up"] = ramp
    mapper = AddJacobianReferenceMapper(
        builder,
        arm,
        task=task,
        max_order=computed_orders,
        form=config.mapper_form,
        link_derivatives=estimator,
        avoid_joint_limits=config.avoid_joint_limits,
        limit_floor=joint_limit_weight_floor(config),
    )
    for name, port in zip(ORDER_NAMES, cartesian, strict=False):
        builder.Connect(port, mapper.GetInputPort(f"cartesian_{name}"))
    systems["mapper"] = mapper
    if config.null_space:
        stiffness, damping, nominal = parameters.null_space
        pd = AddNullSpacePD(
            builder,
            arm,
            stiffness,
            damping,
            nominal,
            link_derivatives=estimator,
            mapper=None if config.ramp_up or parameters.link_clearance else mapper,
            max_speed=parameters.null_space_max_speed,
        )
        systems["null_space_pd"] = pd
        sources = [pd.GetOutputPort(f"null_{name}") for name in ORDER_NAMES[:computed_orders]]
        if parameters.link_clearance is not None:  # q'_c and its derivatives added (5.6)
            clear = AddLinkClearance(builder, arm, parameters.link_clearance, sources, estimator)
            systems["link_clearance"] = clear
            sources = [clear.GetOutputPort(f"null_{o}") for o in ORDER_NAMES[:computed_orders]]
            for name, port in zip(ORDER_NAMES, sources, strict=False):
                if not config.ramp_up:
                    builder.Connect(port, mapper.GetInputPort(f"null_{name}"))
        if config.ramp_up:
            # The null-space motion is ramped up like the task references: at t = 0 a start
            # near a joint limit would otherwise get the weighted projector's motion as a step.
            null_ramp = AddRampUpScaler(
                builder, arm.n_dof, n_orders=computed_orders, sources=sources, name="null_ramp_up"
            )
            for name in ORDER_NAMES[:computed_orders]:
                builder.Connect(
                    null_ramp.GetOutputPort(name), mapper.GetInputPort(f"null_{name}")
                )
            systems["null_ramp_up"] = null_ramp
    joint_references = mapper
    speed_limits = parameters.joint_speed_limits
    if speed_limits is not None:
        joint_references = AddJointSpeedLimiter(
            builder,
            speed_limits,
            computed_orders,
            sources=[
                mapper.GetOutputPort(f"joint_{name}_reference")
                for name in ORDER_NAMES[:computed_orders]
            ],
        )
        systems["joint_speed_limiter"] = joint_references
    for name in ORDER_NAMES[: config.reference_orders]:
        builder.Connect(
            joint_references.GetOutputPort(f"joint_{name}_reference"),
            esp.GetInputPort(f"joint_{name}_reference"),
        )
    logged = {
        "tcp_position": tcp.get_tcp_position_output_port(),
        "tcp_velocity": tcp.get_tcp_velocity_output_port(),
        "link_state": plant.get_state_output_port(),
        "motor_state": drive.get_motor_state_output_port(),
        "motor_torque": esp.get_motor_torque_output_port(),
        "link_acceleration": estimator.get_link_acceleration_output_port(),
        "link_jerk": estimator.get_link_jerk_output_port(),
    }
    for name, port in zip(ORDER_NAMES, cartesian, strict=False):
        logged[f"cartesian_{name}"] = port
    for name in ORDER_NAMES[:computed_orders]:
        logged[f"joint_{name}_reference"] = joint_references.GetOutputPort(
            f"joint_{name}_reference"
        )
    if config.orientation:
        logged["tcp_orientation"] = tcp.get_tcp_orientation_output_port()
    return logged

