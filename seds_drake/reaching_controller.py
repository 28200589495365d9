"""The reaching controller as one object: state in, motor torque out, one compiled call per tick.

The modular reaching diagram (``seds_drake.diagrams.reaching``) evaluates
the control chain as nine LeafSystems per tick: TcpPose, SedsSystem
(+ QuatDsSystem), RampUpScaler, NullSpacePD, LinkDerivativeEstimator,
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

from seds_drake.constants import DLS_EPSILON, RAMP_UP_RATES
from seds_drake.dynamics import ChainDynamics
from seds_drake.esp import DEFAULT_STEP_S, ElasticArmModel, EspLaw, ModalDamping
from seds_drake.esp.damping import damping_arguments
from seds_drake.kernels import esp as esp_kernels
from seds_drake.kernels.reaching import controller_step
from seds_drake.reference_mapping import FORMS
from seds_drake.springs import JointSprings
from seds_drake.validation import (
    as_choice,
    as_int,
    as_number,
    as_per_joint,
    as_scale,
    as_unit_quaternions,
    as_vector,
    require_stable_model,
)

__all__ = ["ControllerSettings", "LinkSpeedExceeded", "ReachingController", "SignalLayout"]

ORDER_NAMES = ("velocity", "acceleration", "jerk", "snap")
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
        A link speed above this (rad/s) is reported as divergence (:meth:`check_state`).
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
    joint_limits: tuple[np.ndarray, np.ndarray, float, float] | None = None
    epsilon: float = DLS_EPSILON
    mapper_form: str = "thesis"
    task: str = "position"
    torque_limits: np.ndarray | None = None
    step: float = DEFAULT_STEP_S
    max_joint_speed: float = math.inf
    ramp_start_time: float = field(default=0.0)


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
        parts += [("saturated", n)]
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
        )
        return np.array([s[name].start for name in names], dtype=np.int64)


def _require_stable(model, name: str) -> None:
    if hasattr(model, "require_stable"):
        require_stable_model(model, name)
    elif hasattr(model, "is_stable") and not model.is_stable():
        raise ValueError(f"{name} is not stable (margin {model.stability_margin():.3g})")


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
        _require_stable(seds, "the SEDS model")
        if getattr(seds, "n_features_in_", None) != 3:
            raise ValueError("the position motion generator must be a fitted 3-D SEDS model")
        task = as_choice(settings.task, ("position", "pose"), "task")
        if task == "pose":
            if quatds is None:
                raise ValueError("the pose task needs a QuatDS model")
            _require_stable(quatds, "the QuatDS model")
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
        self._chain_joints = dof.copy()
        self.m = 6 if task == "pose" else 3
        self.pose = task == "pose"
        self.layout = SignalLayout.create(n, self.m, self.computed_orders)
        self._offsets = self.layout.offsets(self.computed_orders)
        self.signals = np.zeros(self.layout.size)
        self._terms = np.zeros((esp_kernels.ROWS, n))
        # springs and ESP
        k0, a, linear = settings.springs.packed()
        modal, damping, twice_ratio = damping_arguments(self.law.damping)
        self._torque_limits = (
            np.zeros(n)
            if settings.torque_limits is None
            else as_per_joint(settings.torque_limits, n, "torque limits", positive=True)
        )
        self._esp = (
            k0,
            a,
            linear,
            modal,
            damping,
            twice_ratio,
            self._model.step,
            self.law.motor_inertia,
            self.law.kp,
            self.law.kd,
            self._torque_limits,
            settings.torque_limits is not None,
        )
        # SEDS
        mu, prec, A, b, log_norm, binom = seds._kernel_args
        self._seds = (
            np.asarray(seds.attractor_, dtype=float),
            mu,
            prec,
            A,
            b,
            log_norm,
            binom,
            self.scale,
        )
        # QuatDS
        if self.pose:
            quatds._check_fitted()
            self._quatds = (
                True,
                quatds.attractor_,
                quatds.means_,
                quatds._chol_inv,
                quatds._log_norm,
                quatds.A_,
                float(quatds.dt_),
            )
        else:
            z4 = np.array([1.0, 0.0, 0.0, 0.0])
            self._quatds = (
                False,
                z4,
                z4[None, :].copy(),
                np.eye(3)[None],
                np.zeros(1),
                np.zeros((1, 3, 3)),
                1.0,
            )
        # ramp-up, null space, joint limits, mapping
        ramp = settings.ramp_rates is not None
        rates = np.ones(4) if not ramp else np.asarray(settings.ramp_rates, dtype=float)
        if rates.shape != (4,) or not np.all(np.isfinite(rates)) or np.any(rates <= 0):
            raise ValueError(f"ramp_rates must be 4 numbers > 0, got {settings.ramp_rates!r}")
        if settings.null_space is None:
            ns = (False, np.zeros(n), np.zeros(n), np.zeros(n))
        else:
            stiffness, damping_ns, nominal = settings.null_space
            ns = (
                True,
                as_per_joint(stiffness, n, "null-space stiffness", nonnegative=True),
                as_per_joint(damping_ns, n, "null-space damping", nonnegative=True),
                as_vector(nominal, n, "null-space nominal posture"),
            )
        if settings.joint_limits is None:
            limits = (False, np.zeros(n), np.ones(n), 1.0, 1.0)
        else:
            lower, upper, buffer, floor = settings.joint_limits
            lower = as_vector(lower, n, "lower joint limits", finite=False)
            upper = as_vector(upper, n, "upper joint limits", finite=False)
            if not np.all(lower < upper):
                raise ValueError("joint limits need lower < upper")
            limits = (
                True,
                lower,
                upper,
                as_number(buffer, "limit buffer", minimum=0.0, strict_minimum=True),
                as_number(floor, "limit floor", minimum=0.0, strict_minimum=True, maximum=1.0),
            )
        self._rest = (
            ramp,
            rates,
            float(settings.ramp_start_time),
            *ns,
            *limits,
            as_number(settings.epsilon, "epsilon", minimum=0.0, strict_minimum=True),
            settings.mapper_form == "derivative",
            _BINOM[:4, :4].copy(),
            self.computed_orders,
            self.reference_orders,
        )
        self._binom_kinematics = _BINOM[:4, :4].copy()
        self.max_joint_speed = float(settings.max_joint_speed)
        self._no_orientation = np.array([1.0, 0.0, 0.0, 0.0])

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

        Raises ValueError naming the input when one is not finite, and
        RuntimeError when the torque is not finite.
        """
        return self._step(t, q, v, theta, theta_dot, target, target_orientation, check=True)

    def _step(self, t, q, v, theta, theta_dot, target, target_orientation, check: bool):
        n = self.n
        if check:
            q = as_vector(q, n, "q")
            v = as_vector(v, n, "v")
            theta = as_vector(theta, n, "theta")
            theta_dot = as_vector(theta_dot, n, "theta_dot")
            target = as_vector(target, 3, "target")
            t = as_number(t, "t")
        if self.pose:
            if target_orientation is None:
                raise ValueError("the pose task needs target_orientation")
            if check:
                target_orientation = as_unit_quaternions(target_orientation, "target_orientation")
        else:
            target_orientation = self._no_orientation
        status = controller_step(
            t,
            q,
            v,
            theta,
            theta_dot,
            target,
            target_orientation,
            *self._chain,
            *self._tcp,
            self._chain_joints,
            self._binom_kinematics,
            *self._esp,
            *self._seds,
            *self._quatds,
            *self._rest,
            self.signals,
            self._offsets,
            self._terms,
        )
        if status != esp_kernels.OK:
            raise self._model._not_positive_definite(status, q, v, self._terms[esp_kernels.Q_DDOT])
        u = self.signals[self.layout.slices["motor_torque"]]
        if not math.isfinite(u.sum()):
            raise RuntimeError(
                f"ReachingController: the motor torque is not finite ({u}) at t = {t} s, "
                f"q = {np.asarray(q)}, v = {np.asarray(v)}, theta = {np.asarray(theta)}, "
                f"theta_dot = {np.asarray(theta_dot)}"
            )
        return u.copy()

    def signal(self, name: str) -> np.ndarray:
        """A copy of one signal of the last :meth:`step` (see :class:`SignalLayout`)."""
        return self.signals[self.layout.slices[name]].copy()

    def speed_exceeded(self, v) -> bool:
        """True if a link speed exceeds ``settings.max_joint_speed``."""
        return not bool(np.all(np.abs(v) < self.max_joint_speed))
