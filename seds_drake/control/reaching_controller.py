"""The reaching controller as one object: state in, motor torque out, one compiled call per tick.

The modular reaching diagram (``seds_drake.diagrams.reaching``) evaluates
the control chain as nine LeafSystems per tick: TcpPose, SedsSystem
(+ QuatDSSystem), RampUpScaler, NullSpacePD, LinkDerivativeEstimator,
JacobianReferenceMapper and EspController.  :class:`ReachingController`
computes the same torque from the same measurements with one call of
:func:`seds_drake.kernels.reaching.controller_step`, which composes the same
kernels in the same order.  It holds no simulator and no ports, so it can run
inside any real-time loop (a real arm's 1 kHz callback)::

    controller = ReachingController(plant, tcp_frame, seds, settings=ControllerSettings(...))
    u = controller.step(t, q, v, theta, theta_dot, target)      # (n,) N m

``seds_drake.diagrams.reaching.reaching_controller(config, seds)`` builds one
from a ``ReachingConfig``, and ``ReachingControllerSystem`` wraps it as one
LeafSystem (the reaching diagram's default).

:meth:`ReachingController.step` also fills :attr:`ReachingController.signals`,
one row holding everything it computed (:class:`SignalLayout`): the TCP pose
and velocity, q'' and q''', the Cartesian and joint references of every order
computed and the saturation flags, so that a simulation logs them without
evaluating anything twice.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Frame

from seds_drake.arm.dynamics import ChainDynamics
from seds_drake.arm.springs import JointSprings
from seds_drake.control.esp import DEFAULT_STEP_S, ElasticArmModel, EspLaw, ModalDamping
from seds_drake.control.esp.damping import damping_arguments
from seds_drake.control.link_clearance import LinkClearance
from seds_drake.control.reference_mapping import FORMS
from seds_drake.core.constants import DLS_EPSILON, ORDER_NAMES, RAMP_UP_RATES
from seds_drake.core.validation import (
    as_choice,
    as_int,
    as_number,
    as_per_joint,
    as_positive,
    as_scale,
    as_unit_quaternions,
    as_vector,
    require_fitted,
    require_stable_model,
)
from seds_drake.ds.modulation import DEFAULT_GAMMA_CUTOFF
from seds_drake.ds.obstacles import ObstacleField
from seds_drake.ds.speed_limit import check_joint_speed_limits, check_limit, check_max_speed
from seds_drake.kernels import esp as esp_kernels
from seds_drake.kernels import reaching as step_kernels
from seds_drake.kernels.reaching import packed_step

__all__ = ["ControllerSettings", "LinkSpeedExceeded", "ReachingController", "SignalLayout"]

_BINOM = np.array([[float(math.comb(k, m)) for m in range(5)] for k in range(5)])


class LinkSpeedExceeded(RuntimeError):
    """A link moved faster than the controller's ``max_joint_speed``: the run is diverging."""


@dataclass(frozen=True)
class ControllerSettings:
    """Everything the control chain needs besides the plant and the models.

    Attributes
    ----------
    scale : float
        Motion-generator scale s (> 0).
    reference_orders : {1, 2, 3, 4}
        Highest reference order given to the ESP law.
    springs : JointSprings
        The controller's spring model.
    motor_inertia, K_P, K_D : arrays of shape (n,)
    damping : array of shape (n,) or ModalDamping
        The link damping D to inject.
    ramp_rates : tuple of 4 floats or None
        rho per order (5.10), 1/s; None: no ramp-up.
    null_space : (stiffness, damping, nominal) arrays of shape (n,), or None
        The null-space PD (5.6); None: no null-space motion.
    null_space_max_speed : float or None
        The null-space PD's pull K (q_nom - q) saturated smoothly at this speed per
        joint, rad/s (:class:`~seds_drake.systems.null_space_pd.NullSpacePD`); None:
        the linear PD (5.6).
    joint_limits : (lower, upper, buffer, floor) or None
        Joint-limit weights of the null-space projector; None: unweighted.
    epsilon : float
        DLS damping of the mapping.
    mapper_form : {"thesis", "derivative"}
    task : {"position", "pose"}
    torque_limits : array of shape (n,) or None
        The motors' torque limits, N m: the command is clipped to them.
    step : float
        Finite-difference step of the ESP terms, s.
    max_joint_speed : float
        A link speed above this (rad/s) stops a tick with :class:`LinkSpeedExceeded`.
    max_speed : float or None
        Speed limit of the motion generator, m/s (:mod:`seds_drake.ds.speed_limit`:
        the flow is time-scaled so that its speed stays below it, with exact
        derivatives); None: off.
    max_acceleration, max_jerk : float or None
        Bounds of the motion generator's frozen acceleration (m/s^2) and jerk (m/s^3)
        beside ``max_speed`` (:func:`seds_drake.ds.speed_limit.bounded_derivatives`:
        the speed is bounded exactly, the sent acceleration and jerk only through
        the frozen factor); None: off. Not with obstacles.
    joint_speed_limits : array of shape (n,) or None
        Speed limits of the joint references, rad/s: the joint reference curve is
        time-scaled so that ``sum_i (q'_i / limit_i)^2`` stays below 1, with exact
        derivatives (:func:`seds_drake.ds.speed_limit.joint_speed_limited_references`);
        None: off.
    obstacles : ObstacleField or None
        Obstacles in the world frame, grown for the TCP: the position flow is
        modulated around them (:mod:`seds_drake.ds.modulation`, its default rho and
        cutoff), after which ``max_speed`` applies; None or empty: not modulated.
    obstacle_speed : float or None
        With obstacles: the speed limit on a grown surface, m/s, blended to
        ``max_speed`` at the modulation's cutoff
        (:class:`~seds_drake.ds.modulation.ModulatedSEDS` ``surface_speed``); None: the
        constant ``max_speed``.
    link_clearance : LinkClearance or None
        The links' clearance task (:mod:`seds_drake.control.link_clearance`): its
        velocity and derivatives are added to the null-space PD's (needs
        ``null_space``); None: off.
    """

    scale: float
    reference_orders: int
    springs: JointSprings
    motor_inertia: np.ndarray
    damping: np.ndarray | ModalDamping
    K_P: np.ndarray
    K_D: np.ndarray
    ramp_rates: tuple[float, ...] | None = tuple(RAMP_UP_RATES)
    null_space: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
    null_space_max_speed: float | None = None
    joint_limits: tuple[np.ndarray, np.ndarray, float, float] | None = None
    epsilon: float = DLS_EPSILON
    mapper_form: str = "thesis"
    task: str = "position"
    torque_limits: np.ndarray | None = None
    step: float = DEFAULT_STEP_S
    max_joint_speed: float = math.inf
    max_speed: float | None = None
    max_acceleration: float | None = None
    max_jerk: float | None = None
    joint_speed_limits: np.ndarray | None = None
    ramp_start_time: float = field(default=0.0)
    obstacles: ObstacleField | None = None
    obstacle_speed: float | None = None
    link_clearance: LinkClearance | None = None


@dataclass(frozen=True)
class SignalLayout:
    """Where each signal sits in :attr:`ReachingController.signals` (name -> slice)."""

    slices: dict[str, slice]
    size: int

    @classmethod
    def create(cls, n: int, m: int, computed_orders: int) -> SignalLayout:
        parts = [
            ("motor_torque", n),
            ("link_state", 2 * n),
            ("motor_state", 2 * n),
            ("tcp_position", 3),
            ("tcp_velocity", 3),
            ("tcp_orientation", 4),
            ("link_acceleration", n),
            ("link_jerk", n),
        ]
        parts += [(f"cartesian_{ORDER_NAMES[k]}", m) for k in range(computed_orders)]
        parts += [(f"joint_{ORDER_NAMES[k]}_reference", n) for k in range(computed_orders)]
        parts += [("saturated", n), ("motor_velocity_reference", n)]
        slices, start = {}, 0
        for name, size in parts:
            slices[name] = slice(start, start + size)
            start += size
        return cls(slices, start)

    def offsets(self, computed_orders: int) -> np.ndarray:
        """The kernel's block starts (see :func:`~seds_drake.kernels.reaching.controller_step`)."""
        s = self.slices
        names = (
            "motor_torque",
            "tcp_position",
            "tcp_velocity",
            "tcp_orientation",
            "link_acceleration",
            "link_jerk",
            "cartesian_velocity",
            "joint_velocity_reference",
            "saturated",
            "link_state",
            "motor_state",
            "motor_velocity_reference",
        )
        return np.array([s[name].start for name in names], dtype=np.int64)


def _vector(value, n: int, name: str) -> np.ndarray:
    # The cheap part of validation.as_vector (shape); finiteness is checked once for all inputs.
    array = np.asarray(value, dtype=float)
    if array.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got {array.shape}")
    return array


class ReachingController:
    """SEDS (+ QuatDS) -> ramp-up -> mapping with null space -> ESP+, one call per tick.

    Parameters
    ----------
    plant : MultibodyPlant
        The finalized arm plant (a serial chain of revolute joints); its
        dynamics and kinematics are read once.
    tcp_frame : Frame
        The task frame, carried by the chain's last moving body.
    seds : SEDS
        A fitted, stable 3-D position motion generator.
    quatds : QuatDS, optional
        The orientation generator; needed for ``settings.task == "pose"``.
    settings : ControllerSettings
    """

    def __init__(
        self,
        plant: MultibodyPlant,
        tcp_frame: Frame,
        seds,
        quatds=None,
        *,
        settings: ControllerSettings,
    ) -> None:
        if not isinstance(settings, ControllerSettings):
            raise ValueError("settings must be a ControllerSettings")
        require_stable_model(seds, "the SEDS model")
        if getattr(seds, "n_features_in_", None) != 3:
            raise ValueError("the position motion generator must be a fitted 3-D SEDS model")
        task = as_choice(settings.task, ("position", "pose"), "task")
        if task == "pose":
            if quatds is None:
                raise ValueError("the pose task needs a QuatDS model")
            require_stable_model(quatds, "the QuatDS model")
        as_choice(settings.mapper_form, FORMS, "mapper_form")
        self.settings = settings
        self.scale = as_scale(settings.scale)
        self.reference_orders = as_int(
            settings.reference_orders, "reference_orders", minimum=1, maximum=4
        )
        self.computed_orders = max(3, self.reference_orders)
        chain = ChainDynamics(plant)
        self.n = n = chain.n
        self._model = ElasticArmModel(plant, settings.springs, settings.step, backend="compiled")
        self.law = EspLaw(
            self._model,
            settings.motor_inertia,
            settings.damping,
            settings.K_P,
            settings.K_D,
            mode="velocity",
        )
        params, dof, gravity = chain.packed()
        self._chain = (params, dof, gravity)
        last = plant.GetJointByName(chain.joint_names[-1])
        context = plant.CreateDefaultContext()
        X_LT = plant.CalcRelativeTransform(context, last.frame_on_child(), tcp_frame)
        self._tcp = (np.ascontiguousarray(X_LT.rotation().matrix()), X_LT.translation().copy())
        self.m = 6 if task == "pose" else 3
        self.pose = task == "pose"
        self.layout = SignalLayout.create(n, self.m, self.computed_orders)
        self._u_slice = self.layout.slices["motor_torque"]
        self._offsets = self.layout.offsets(self.computed_orders)
        self.signals = np.zeros(self.layout.size)
        self._terms = np.zeros((esp_kernels.ROWS, n))
        k = step_kernels
        joints = np.zeros((k.JOINT_ROWS, n))
        scalars = np.zeros(k.SCALARS)
        flags = np.zeros(k.FLAGS, dtype=np.int64)
        blocks = (joints, scalars, flags)
        arguments = dict(
            zip(
                ("params", "dof", "gravity", "R_LT", "p_LT"),
                (*self._chain, *self._tcp),
                strict=True,
            )
        )
        arguments.update(_esp_arguments(settings, self.law, self._model.step, *blocks))
        arguments.update(_seds_arguments(seds, settings, self.scale, *blocks))
        arguments.update(_quatds_arguments(quatds if self.pose else None, *blocks))
        arguments.update(_obstacle_arguments(settings, *blocks))
        arguments.update(_clearance_arguments(settings, *blocks))
        arguments.update(
            _mapping_arguments(settings, self.computed_orders, self.reference_orders, *blocks)
        )
        arguments.update(joints=joints, scalars=scalars, flags=flags, offsets=self._offsets)
        # One float and one int vector for the tick's compiled call; the settings below
        # are views into them, so that a change (max_joint_speed) reaches the kernel.
        self._floats, self._ints, views = step_kernels.pack_step_arguments(arguments)
        self._joints, self._scalars, self._flags = views["joints"], views["scalars"], views["flags"]
        self.max_joint_speed = as_positive(
            settings.max_joint_speed, "max_joint_speed", allow_inf=True
        )
        # A tick with its own speed guard (a System's Parameter) runs on a copy of the packed
        # floats whose guard entry it overwrites, so the controller's own setting stays as is.
        at = step_kernels.FLOAT_ARGUMENTS.index("scalars")
        self._guard_at = int(self._ints[4 + at]) + step_kernels.MAX_SPEED
        self._guarded = self._floats.copy()

    @property
    def max_joint_speed(self) -> float:
        """Link speed (rad/s) at which a tick raises :class:`LinkSpeedExceeded`."""
        return float(self._scalars[step_kernels.MAX_SPEED])

    @max_joint_speed.setter
    def max_joint_speed(self, value: float) -> None:
        self._scalars[step_kernels.MAX_SPEED] = as_positive(
            value, "max_joint_speed", allow_inf=True
        )

    # -- the tick ---------------------------------------------------------------------------------

    def step(self, t, q, v, theta, theta_dot, target, target_orientation=None) -> np.ndarray:
        """The motor torque u (n,), N m, for the measured state at time t (s) and the target.

        Parameters
        ----------
        t : float
            Time since the motion started (the ramp-up (5.10) runs on it), s.
        q, v : arrays of shape (n,)
            Link positions (rad) and velocities (rad/s).
        theta, theta_dot : arrays of shape (n,)
            Motor positions and velocities.
        target : array of shape (3,)
            Target TCP position, world frame, m.
        target_orientation : array of shape (4,), optional
            Target orientation (w, x, y, z), world frame; the pose task needs it.

        Raises ValueError naming the input when one is not finite,
        :class:`LinkSpeedExceeded` when a link is faster than
        ``max_joint_speed``, and RuntimeError when the torque is not finite.

        The target is not judged here (a tick has no time for it): a finite
        target out of the arm's reach gives the torque towards it, so the arm
        stretches out, its motors saturate at their limits and the hand never
        arrives; a non-finite one raises the ValueError above.  Run
        :func:`seds_drake.control.targets.check_target` on each target before
        the loop starts; it refuses both, naming the target and the reach.
        """
        n = self.n
        parts = [
            _vector(q, n, "q"),
            _vector(v, n, "v"),
            _vector(theta, n, "theta"),
            _vector(theta_dot, n, "theta_dot"),
            _vector(target, 3, "target"),
        ]
        if self.pose:
            if target_orientation is None:
                raise ValueError("the pose task needs target_orientation")
            parts.append(as_unit_quaternions(target_orientation, "target_orientation"))
        return self.tick(as_number(t, "t"), np.concatenate(parts), self.signals).copy()

    def packed_arguments(self) -> tuple[np.ndarray, np.ndarray]:
        """The float and int vectors that :meth:`tick` passes to the compiled call.

        The arrays themselves, not copies: a setting written through the
        controller (``max_joint_speed``) shows in them.  Their layout is
        :func:`seds_drake.kernels.reaching.pack_step_arguments`'s.
        """
        return self._floats, self._ints

    def input_names(self) -> list[tuple[str, int]]:
        """The blocks of :meth:`tick`'s ``inputs``: (name, size) in order."""
        n = self.n
        names = [("q", n), ("v", n), ("theta", n), ("theta_dot", n), ("target", 3)]
        return names + ([("target_orientation", 4)] if self.pose else [])

    def tick(
        self,
        t: float,
        inputs: np.ndarray,
        signals: np.ndarray,
        max_joint_speed: float | None = None,
    ) -> np.ndarray:
        """One tick on packed inputs, the hot path; returns the torque (a view of ``signals``).

        ``inputs`` = [q; q'; theta; theta'; target (3); target orientation (4,
        pose task)] (float64, :meth:`input_names`); ``signals`` (``layout.size``,
        float64) receives the torque and every signal of :class:`SignalLayout`
        (:attr:`signals` or, in ReachingControllerSystem, its discrete state).
        ``max_joint_speed`` (rad/s, not checked: the caller's) guards this tick
        only; None: :attr:`max_joint_speed`.  Nothing but ``signals`` keeps a
        value from one tick to the next.
        """
        if max_joint_speed is None:
            floats = self._floats
        else:
            floats = self._guarded
            floats[self._guard_at] = max_joint_speed
        status = packed_step(t, inputs, floats, self._ints, signals, self._terms)
        if status != esp_kernels.OK:
            self._raise(status, t, inputs, floats[self._guard_at])
        return signals[self._u_slice]

    def _raise(self, status: int, t: float, inputs: np.ndarray, max_joint_speed: float) -> None:
        n = self.n
        q, v = inputs[:n], inputs[n : 2 * n]
        if status == step_kernels.NOT_FINITE_INPUT:
            start = 0
            for name, size in self.input_names():
                as_vector(inputs[start : start + size], size, name)
                start += size
        if status == step_kernels.SPEED_EXCEEDED:
            raise LinkSpeedExceeded(
                f"a link speed exceeded {max_joint_speed} rad/s: {np.round(v, 2)}"
            )
        if status == step_kernels.NOT_FINITE_TORQUE:
            raise RuntimeError(
                f"ReachingController: the motor torque would not be finite "
                f"({self._terms[esp_kernels.U]}) at t = {t} s, q = {q}, v = {v}, "
                f"theta = {inputs[2 * n : 3 * n]}, theta_dot = {inputs[3 * n : 4 * n]}"
            )
        raise self._model.not_positive_definite_error(status, q, v, self._terms[esp_kernels.Q_DDOT])

    def signal(self, name: str) -> np.ndarray:
        """A copy of one signal of the last :meth:`step` (see :class:`SignalLayout`)."""
        return self.signals[self.layout.slices[name]].copy()


# -- the kernel's arguments, block by block (each writes its rows, scalars and flags) ----------


def _esp_arguments(settings, law, step, joints, scalars, flags) -> dict:
    """The springs, the ESP law's gains and damping, the torque limits."""
    k = step_kernels
    n = joints.shape[1]
    k0, a, linear = settings.springs.packed()
    modal, damping, twice_ratio = damping_arguments(law.damping)
    joints[k.K0], joints[k.SPRING_A], joints[k.DAMPING] = k0, a, damping
    joints[k.MOTOR_INERTIA], joints[k.KP], joints[k.KD] = law.motor_inertia, law.kp, law.kd
    scalars[k.H], scalars[k.TWICE_RATIO] = step, twice_ratio
    flags[k.MODAL] = modal
    if settings.torque_limits is not None:
        joints[k.TORQUE_LIMIT] = as_per_joint(
            settings.torque_limits, n, "torque limits", positive=True
        )
        flags[k.LIMITED] = 1
    return {"linear": linear}


def _seds_arguments(seds, settings, scale, joints, scalars, flags) -> dict:
    """The position generator's arrays, its scale and the speed limits."""
    k = step_kernels
    arrays = seds.kernel_arrays()
    scalars[k.SCALE] = scale
    scalars[k.MAX_REFERENCE_SPEED] = check_max_speed(settings.max_speed)
    scalars[k.MAX_REFERENCE_ACCELERATION] = check_limit(settings.max_acceleration,
                                                        "max_acceleration")
    scalars[k.MAX_REFERENCE_JERK] = check_limit(settings.max_jerk, "max_jerk")
    obstacles = settings.obstacles
    if obstacles is not None and len(obstacles) and not (
            math.isinf(scalars[k.MAX_REFERENCE_ACCELERATION])
            and math.isinf(scalars[k.MAX_REFERENCE_JERK])):
        raise ValueError("max_acceleration and max_jerk are not available with obstacles "
                         "(the modulated flow takes the speed limit only)")
    if settings.joint_speed_limits is not None:
        limits = settings.joint_speed_limits
        joints[k.JOINT_SPEED] = check_joint_speed_limits(limits, joints.shape[1])
        flags[k.JOINT_LIMITED] = 1
    return {
        "attractor": np.asarray(seds.attractor_, dtype=float),
        "mu": arrays.means,
        "prec": arrays.precisions,
        "A": arrays.A,
        "b": arrays.b,
        "log_norm": arrays.log_norm,
        "binom_seds": arrays.binom,
    }


def _obstacle_arguments(settings, joints, scalars, flags) -> dict:
    """The obstacle table of the modulated flow (world frame), or an empty one."""
    k = step_kernels
    obstacles = settings.obstacles
    scalars[k.OBSTACLE_RHO], scalars[k.OBSTACLE_CUTOFF] = 1.0, DEFAULT_GAMMA_CUTOFF
    scalars[k.OBSTACLE_SPEED] = math.inf
    if settings.obstacle_speed is not None:
        scalars[k.OBSTACLE_SPEED] = as_positive(settings.obstacle_speed, "obstacle_speed")
    if obstacles is None or len(obstacles) == 0:
        return {"obstacle_table": np.zeros((0, k.OBSTACLE_COLUMNS))}
    if not isinstance(obstacles, ObstacleField):
        raise ValueError(f"obstacles must be an ObstacleField, got {type(obstacles).__name__}")
    kind, centre, rot, axes, power, size = obstacles.packed()
    table = np.zeros((len(obstacles), k.OBSTACLE_COLUMNS))
    table[:, k.OBSTACLE_CENTRE : k.OBSTACLE_CENTRE + 3] = centre
    table[:, k.OBSTACLE_ROT : k.OBSTACLE_ROT + 9] = rot.reshape(-1, 9)
    table[:, k.OBSTACLE_AXES : k.OBSTACLE_AXES + 3] = axes
    table[:, k.OBSTACLE_SIZE] = size
    table[:, k.OBSTACLE_KIND] = kind
    table[:, k.OBSTACLE_POWER] = power
    flags[k.OBSTACLES] = len(obstacles)
    return {"obstacle_table": table}


def _clearance_arguments(settings, joints, scalars, flags) -> dict:
    """The link-clearance task's tables (one flat block) and gains, or an empty block."""
    k = step_kernels
    task = settings.link_clearance
    if task is None or len(task.spheres) == 0 or len(task.obstacles) == 0:
        return {"link_clearance": np.zeros(0)}
    if not isinstance(task, LinkClearance):
        raise ValueError(f"link_clearance must be a LinkClearance, got {type(task).__name__}")
    if settings.null_space is None:
        raise ValueError("link_clearance needs the null space (null_space)")
    scalars[k.CLEARANCE_GAIN], scalars[k.CLEARANCE_INFLUENCE] = task.gain, task.influence_m
    scalars[k.CLEARANCE_STEP] = task.step_s
    flags[k.LINK_SPHERES], flags[k.CLEARANCE_OBSTACLES] = len(task.spheres), len(task.obstacles)
    return {"link_clearance": np.concatenate([task.spheres.ravel(), task.obstacles.ravel()])}


def _quatds_arguments(quatds, joints, scalars, flags) -> dict:
    """The orientation generator's arrays (pose task), or placeholders the kernel skips."""
    k = step_kernels
    if quatds is not None:
        require_fitted(quatds, "A_", "fit or load the QuatDS model first")
        arrays = quatds.kernel_arrays()
        scalars[k.QUATDS_DT] = arrays.dt
        flags[k.POSE] = 1
        parts = (arrays.attractor, arrays.means, arrays.chol_inv, arrays.log_norm, arrays.A)
    else:
        z4 = np.array([1.0, 0.0, 0.0, 0.0])
        scalars[k.QUATDS_DT] = 1.0
        parts = (z4, z4[None, :].copy(), np.eye(3)[None], np.zeros(1), np.zeros((1, 3, 3)))
    names = ("q_att", "q_means", "q_chol_inv", "q_log_norm", "q_mats")
    return dict(zip(names, parts, strict=True))


def _mapping_arguments(
    settings, computed_orders, reference_orders, joints, scalars, flags
) -> dict:
    """The ramp-up, the null-space PD, the joint-limit weights and the mapping's form."""
    k = step_kernels
    n = joints.shape[1]
    rates = np.ones(4)
    if settings.ramp_rates is not None:
        rates = np.asarray(settings.ramp_rates, dtype=float)
        if rates.shape != (4,) or not np.all(np.isfinite(rates)) or np.any(rates <= 0):
            raise ValueError(f"ramp_rates must be 4 numbers > 0, got {settings.ramp_rates!r}")
        flags[k.RAMP] = 1
    scalars[k.RAMP_START] = as_number(settings.ramp_start_time, "ramp_start_time")
    if settings.null_space is not None:
        stiffness, damping_ns, nominal = settings.null_space
        joints[k.NS_STIFFNESS] = as_per_joint(
            stiffness, n, "null-space stiffness", nonnegative=True
        )
        joints[k.NS_DAMPING] = as_per_joint(damping_ns, n, "null-space damping", nonnegative=True)
        joints[k.NS_NOMINAL] = as_vector(nominal, n, "null-space nominal posture")
        flags[k.NULL_SPACE] = 1
    scalars[k.NS_MAX_SPEED] = check_limit(settings.null_space_max_speed, "null_space_max_speed")
    joints[k.UPPER] = 1.0
    scalars[k.LIMIT_BUFFER] = scalars[k.LIMIT_FLOOR] = 1.0
    if settings.joint_limits is not None:
        lower, upper, buffer, floor = settings.joint_limits
        lower = as_vector(lower, n, "lower joint limits", finite=False)
        upper = as_vector(upper, n, "upper joint limits", finite=False)
        if not np.all(lower < upper):
            raise ValueError("joint limits need lower < upper")
        joints[k.LOWER], joints[k.UPPER] = lower, upper
        scalars[k.LIMIT_BUFFER] = as_positive(buffer, "limit buffer")
        scalars[k.LIMIT_FLOOR] = as_number(
            floor, "limit floor", minimum=0.0, strict_minimum=True, maximum=1.0
        )
        flags[k.WEIGHTED] = 1
    scalars[k.EPSILON] = as_positive(settings.epsilon, "epsilon")
    flags[k.DERIVATIVE_FORM] = settings.mapper_form == "derivative"
    flags[k.COMPUTED_ORDERS] = computed_orders
    flags[k.REFERENCE_ORDERS] = reference_orders
    return {"rates": rates, "binom": _BINOM[:4, :4].copy()}
