"""EspController: the ESP+ law (2.8)-(2.9) for an elastic-joint arm, as a Drake system.

::

                                     +---------------+
    link_state --------------------->|               |
    motor_state -------------------->|               |
    joint_position_reference ------->|               |
    joint_velocity_reference ------->| EspController |----> motor_torque
    joint_acceleration_reference --->|               |
    joint_jerk_reference ----------->|               |
    joint_snap_reference ----------->|               |
                                     +---------------+

Ports (n joints, SI units):

- ``link_state`` (2n): q (rad), q' (rad/s) -- the plant's state.
- ``motor_state`` (2n): theta (rad), theta' (rad/s) -- PythonElasticDrive's motor state.
- ``joint_position_reference`` (n): q_d, rad; used in tracking mode only
  (required there), ignored in velocity mode.
- ``joint_velocity_reference``, ``joint_acceleration_reference``,
  ``joint_jerk_reference``, ``joint_snap_reference`` (n each): q_d', q_d'',
  q_d''', q_d''''.  An unconnected reference port counts as zero (the
  thesis's setting for the snap).
- ``motor_torque`` (n): u, Nm, into PythonElasticDrive's ``motor_torque``.

Modes: ``"velocity"`` (thesis 5.2: q_d := q, so q~ = 0, q~' = q' - q_d',
q~'' = q'' - q_d''; no proportional position error) and ``"tracking"``
(q~ = q - q_d with the position reference).  See :mod:`seds_drake.control.esp`.

With ``control_period = None`` the torque is a direct function of the inputs
(continuous control); with a period T > 0 it is computed at t = 0, T, 2T, ...
and held (zero-order hold, like a real-time controller).

Cost: the inputs are gathered and checked in one compiled call
(:func:`seds_drake.kernels.esp.gather_references`), and the torque comes
from :meth:`EspLaw.torque <seds_drake.control.esp.EspLaw.torque>` (no EspTerms
record), one kernel call on the compiled backend (``backend``, the default
for the arm); the sources connected to the reference ports add what they
take to compute their outputs (``seds-drake bench esp`` measures it).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import BasicVector, Context, DiagramBuilder, LeafSystem

from seds_drake.arm.springs import JointSprings
from seds_drake.control.esp import (
    DEFAULT_STEP_S,
    MODES,
    ElasticArmModel,
    EspLaw,
    EspTerms,
    ModalDamping,
)
from seds_drake.core import constants
from seds_drake.core.validation import as_per_joint
from seds_drake.kernels.esp import (
    BAD_LINK,
    BAD_MOTOR,
    BAD_POSITION,
    BAD_REFERENCES,
    gather_references,
)

#: Names of the reference input ports, by derivative order 0..4.
REFERENCE_PORTS = (
    "joint_position_reference",
    "joint_velocity_reference",
    "joint_acceleration_reference",
    "joint_jerk_reference",
    "joint_snap_reference",
)


class EspController(LeafSystem):
    """ESP+ controller of an elastic-joint arm (thesis (2.8)-(2.10)).

    Parameters
    ----------
    plant : MultibodyPlant
        The finalized arm plant; gravity, M and C are taken from it (its
        parameters, read once, or a private context of it: ``backend``).
    springs : JointSprings
        The joint springs (the controller's model of them).
    motor_inertia : float or array of shape (n,)
        B, kg m^2 (> 0).
    damping : float, array of shape (n,) or ModalDamping
        Link-side damping D to inject: a constant diagonal, Nm s/rad (>= 0),
        or the configuration-dependent :class:`~seds_drake.control.esp.ModalDamping`.
    K_P, K_D : float or array of shape (n,)
        Motor-side PD gains on eta, Nm/rad and Nm s/rad (>= 0).
    mode : {"velocity", "tracking"}
        Reference mode.
    control_period : float or None
        None for continuous control, else the sampling period in seconds.
    step : float
        Finite-difference step along the motion for n', n'' (seconds).
    torque_limits : float or array of shape (n,), optional
        The motors' torque limits, Nm (> 0): the command is clipped to them,
        as the controller of a real arm is told its motors' limits.
    backend : {"auto", "compiled", "plant"}
        How the ESP terms are computed (:class:`~seds_drake.control.esp.ElasticArmModel`):
        by default one compiled kernel per evaluation where the plant is a
        serial chain of revolute joints, else pydrake calls on the plant.
    """

    def __init__(
        self,
        plant: MultibodyPlant,
        springs: JointSprings,
        motor_inertia: ArrayLike,
        damping: ArrayLike | ModalDamping,
        K_P: ArrayLike,  # noqa: N803
        K_D: ArrayLike,  # noqa: N803
        mode: str = "velocity",
        control_period: float | None = None,
        step: float = DEFAULT_STEP_S,
        backend: str = "auto",
        torque_limits: ArrayLike | None = None,
    ):
        super().__init__()
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
        if control_period is not None and not (np.isfinite(control_period) and control_period > 0):
            raise ValueError(f"control_period must be None or > 0 s, got {control_period!r}")
        self.law = EspLaw(
            ElasticArmModel(plant, springs, step, backend), motor_inertia, damping, K_P, K_D, mode
        )
        n = self.law.n
        self.n = n
        self.torque_limits = (
            None
            if torque_limits is None
            else as_per_joint(torque_limits, n, "torque limits", positive=True)
        )
        self.mode = mode
        self.control_period = control_period
        self._x_port = self.DeclareVectorInputPort("link_state", 2 * n)
        self._m_port = self.DeclareVectorInputPort("motor_state", 2 * n)
        self._ref_ports = [self.DeclareVectorInputPort(name, n) for name in REFERENCE_PORTS]
        self._derivative_ports = self._ref_ports[1:]  # q_d' ... q_d''''
        self._zeros = np.zeros(n)
        if control_period is None:
            self._u_port = self.DeclareVectorOutputPort("motor_torque", n, self._calc_torque)
        else:
            index = self.DeclareDiscreteState(n)
            self.DeclarePeriodicDiscreteUpdateEvent(control_period, 0.0, self._update)
            self.DeclareInitializationDiscreteUpdateEvent(self._update)
            self._u_port = self.DeclareStateOutputPort("motor_torque", index)

    # -- ports ------------------------------------------------------------------------------

    def get_link_state_input_port(self):
        return self._x_port

    def get_motor_state_input_port(self):
        return self._m_port

    def get_joint_position_reference_input_port(self):
        return self._ref_ports[0]

    def get_joint_velocity_reference_input_port(self):
        return self._ref_ports[1]

    def get_joint_acceleration_reference_input_port(self):
        return self._ref_ports[2]

    def get_joint_jerk_reference_input_port(self):
        return self._ref_ports[3]

    def get_joint_snap_reference_input_port(self):
        return self._ref_ports[4]

    def get_motor_torque_output_port(self):
        return self._u_port

    # -- evaluation -------------------------------------------------------------------------

    def _reference(self, context: Context, order: int) -> np.ndarray | None:
        port = self._ref_ports[order]
        if not port.HasValue(context):
            return None
        value = port.Eval(context)
        return value

    def evaluate(self, context: Context) -> EspTerms:
        """All ESP terms at this context's inputs (validated; raises ValueError naming the port)."""
        return self.law.evaluate(*self._inputs(context), validate=False)

    def _inputs(self, context: Context):
        """``(q, v, theta, theta_dot, q_d, references)`` of the law, checked, from the ports."""
        n = self.n
        x = self._x_port.Eval(context)
        m = self._m_port.Eval(context)
        zeros = self._zeros
        rows = [
            port.Eval(context) if port.HasValue(context) else zeros
            for port in self._derivative_ports
        ]
        q_d = self._reference(context, 0) if self.mode == "tracking" else None
        references = np.empty((4, n))
        bad = gather_references(x, m, self._zeros if q_d is None else q_d, *rows, references)
        if bad & BAD_REFERENCES:
            names = [REFERENCE_PORTS[i + 1] for i in range(4) if bad & (1 << i)]
            raise ValueError(f"EspController: non-finite values on {names}")
        if self.mode == "tracking" and q_d is None:
            raise ValueError(
                "EspController in tracking mode: joint_position_reference is not connected"
            )
        if bad & BAD_LINK:
            raise ValueError(f"EspController: link_state is not finite: {x}")
        if bad & BAD_MOTOR:
            raise ValueError(f"EspController: motor_state is not finite: {m}")
        if bad & BAD_POSITION:
            raise ValueError(f"EspController: joint_position_reference is not finite: {q_d}")
        # Shapes are the ports' and finiteness is checked above.
        return x[:n], x[n:], m[:n], m[n:], q_d, references

    def _torque(self, context: Context) -> np.ndarray:
        u = self.law.torque(*self._inputs(context), validate=False)
        if not math.isfinite(u.sum()):
            raise RuntimeError(
                f"EspController: the motor_torque output would not be finite ({u}) at "
                f"link_state {self._x_port.Eval(context)}, motor_state {self._m_port.Eval(context)}"
            )
        if self.torque_limits is not None:
            u = np.clip(u, -self.torque_limits, self.torque_limits)
        return u

    def _calc_torque(self, context: Context, output: BasicVector):
        output.SetFromVector(self._torque(context))

    def _update(self, context: Context, discrete_state):
        discrete_state.set_value(self._torque(context))


def AddEspController(  # noqa: N802
    builder: DiagramBuilder,
    arm_plant,
    elastic_joints,
    mode: str = "velocity",
    damping: ArrayLike | ModalDamping | None = None,
    K_P: ArrayLike | None = None,  # noqa: N803
    K_D: ArrayLike | None = None,  # noqa: N803
    control_period: float | None = None,
    step: float = DEFAULT_STEP_S,
    backend: str = "auto",
    torque_limits: ArrayLike | None = None,
) -> EspController:
    """Add an EspController for ``arm_plant`` and wire it to the plant and ``elastic_joints``.

    Connects plant state -> ``link_state``, ``elastic_joints.motor_state`` ->
    ``motor_state`` and ``motor_torque`` -> ``elastic_joints.motor_torque``.
    The reference ports are left to the caller (unconnected ones count as
    zero).  Springs and B are the PythonElasticDrive's own (the controller's model
    is exact); D defaults to the modal damping with the damping ratio
    ``constants.ESP_LINK_DAMPING_RATIO`` against the springs' stiffness at
    zero deflection, K_P and K_D to :mod:`seds_drake.core.constants`.
    """
    n = arm_plant.n_dof
    if damping is None:
        damping = ModalDamping.for_springs(elastic_joints.springs, constants.ESP_LINK_DAMPING_RATIO)
    K_P = constants.ESP_KP_NM_PER_RAD[:n] if K_P is None else K_P  # noqa: N806
    K_D = constants.ESP_KD_NMS_PER_RAD[:n] if K_D is None else K_D  # noqa: N806
    controller = builder.AddSystem(
        EspController(
            arm_plant.plant,
            elastic_joints.springs,
            elastic_joints.motor_inertia,
            damping,
            K_P,
            K_D,
            mode=mode,
            control_period=control_period,
            step=step,
            backend=backend,
            torque_limits=torque_limits,
        )
    )
    controller.set_name("esp_controller")
    plant = arm_plant.plant
    builder.Connect(plant.get_state_output_port(), controller.get_link_state_input_port())
    builder.Connect(
        elastic_joints.get_motor_state_output_port(), controller.get_motor_state_input_port()
    )
    builder.Connect(
        controller.get_motor_torque_output_port(), elastic_joints.get_motor_torque_input_port()
    )
    return controller
