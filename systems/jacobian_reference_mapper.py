"""JacobianReferenceMapper: joint references from Cartesian ones, (5.1)-(5.5) and (5.3).

::

                              ┌──────────────────────────┐
               link_state ───►│                          ├──► joint_velocity_reference
        link_acceleration ───►│                          ├──► joint_acceleration_reference
                link_jerk ───►│                          ├──► joint_jerk_reference
       cartesian_velocity ───►│                          ├──► joint_snap_reference
   cartesian_acceleration ───►│ JacobianReferenceMapper  │
           cartesian_jerk ───►│                          │
           cartesian_snap ───►│                          │
            null_velocity ───►│                          │
        null_acceleration ───►│                          │
                null_jerk ───►│                          │
                null_snap ───►│                          │
                              └──────────────────────────┘

- ``link_state`` (2n): measured link positions and velocities ``[q; q']``
  (the plant's state output).  ``link_acceleration`` and ``link_jerk`` (n
  each): link ``q''`` and ``q'''`` (e.g. from a link-derivative estimator).
- ``cartesian_*`` (m each): the task references; m = 3 for ``task="position"``
  (TCP origin velocity etc. in world, m/s ...), m = 6 for ``task="pose"``
  (Drake's spatial order [angular; translational], world frame).
- ``null_*`` (n each): null-space joint motion and its derivatives
  (:class:`NullSpacePD`).
- outputs (n each, rad/s, rad/s^2, rad/s^3, rad/s^4): ``q'_ref ... q''''_ref``
  (5.3a-c, snap ours); the same names as
  the EspController's reference inputs.

Only the ports up to ``max_order`` are declared: ``cartesian_*``,
``null_*`` and the outputs of orders 1..max_order, ``link_acceleration`` if
``max_order >= 3`` (``J''`` needs ``q''``), ``link_jerk`` if ``max_order == 4``
(``J'''`` needs ``q'''``).  The ``null_*`` inputs are optional as a group:
left unconnected, there is no null-space motion; connecting only some of them
is an error.

Which signals enter J', J'', J''': the *measured* link velocity,
acceleration and jerk, i.e. the time derivatives of ``J(q(t))`` along the
arm's actual motion (the thesis's ``J'(q, q')``, ``J''(q, q', q'')``); see
:mod:`seds_drake.arm.kinematics`.  All outputs come from one computation cached
per context.

Cost: the Jacobian derivatives and the mapping run as compiled kernels
(:mod:`seds_drake.arm.kinematics`, :mod:`seds_drake.control.reference_mapping`),
there is one Drake call per evaluation, and the inputs are read once into one
buffer with a single finiteness check (``seds-drake bench mapping`` measures it).
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Frame
from pydrake.systems.framework import (
    Context,
    DiagramBuilder,
    InputPort,
    LeafSystem,
    OutputPort,
    System,
    ValueProducer,
)

from seds_drake.arm.kinematics import METHODS, TcpKinematics
from seds_drake.control.reference_mapping import (
    FORMS,
    joint_limit_weights,
    map_task_references,
)
from seds_drake.core.constants import (
    DLS_EPSILON,
    JOINT_LIMIT_BUFFER_RAD,
    JOINT_LIMIT_WEIGHT_FLOOR,
    ORDER_NAMES,
)

__all__ = ["JacobianReferenceMapper", "AddJacobianReferenceMapper", "TASKS"]

#: Task kinds and their Jacobian rows (Drake spatial order [angular; translational]).
TASKS = {"position": slice(3, 6), "pose": slice(0, 6)}


class JacobianReferenceMapper(LeafSystem):
    """Cartesian velocity...snap references to joint references with a DLS Jacobian inverse.

    Parameters
    ----------
    plant : MultibodyPlant
        A finalized float MultibodyPlant of the arm (the mapper keeps
        its own context of it).
    frame : Frame
        The task frame (TCP) of ``plant``.
    task : str
        "position" (3 x n Jacobian) or "pose" (6 x n).
    epsilon : float
        DLS damping (> 0) of ``J# = J^T (J J^T + eps I)^-1``.
    max_order : int
        Highest order mapped, 1 (velocity) to 4 (snap).
    form : str
        "thesis" for (5.1) or "derivative" for the exact time
        derivatives of (5.1a); see :mod:`seds_drake.control.reference_mapping`.
    method : str
        "serial" (exact) or "autodiff" Jacobian derivatives.
    joint_limits : tuple[ndarray, ndarray], optional
        ``(lower, upper)`` arrays (n,), rad: the null-space
        projector then uses the weighted inverse of
        :func:`~seds_drake.control.reference_mapping.weighted_dls_inverse` with
        :func:`~seds_drake.control.reference_mapping.joint_limit_weights` at the
        measured q: a joint near a limit keeps its own null-space motion
        (the null-space PD pulls it away from the limit) instead of
        receiving the other joints' null motion mixed in.
    limit_buffer, limit_floor
        The weights' zone width (rad) and value
        at the limit.

    Ports: see the module docstring.
    """

    def __init__(
        self,
        plant: MultibodyPlant,
        frame: Frame,
        task: str = "position",
        epsilon: float = DLS_EPSILON,
        max_order: int = 4,
        form: str = "thesis",
        method: str = "serial",
        joint_limits: tuple[np.ndarray, np.ndarray] | None = None,
        limit_buffer: float = JOINT_LIMIT_BUFFER_RAD,
        limit_floor: float = JOINT_LIMIT_WEIGHT_FLOOR,
    ) -> None:
        super().__init__()
        if task not in TASKS:
            raise ValueError(f"unknown task {task!r}; expected one of {tuple(TASKS)}")
        epsilon = float(epsilon)
        if not np.isfinite(epsilon) or epsilon <= 0.0:
            raise ValueError(f"epsilon must be finite and > 0, got {epsilon}")
        if isinstance(max_order, bool) or not isinstance(max_order, (int, np.integer)):
            raise ValueError(f"max_order must be an integer 1..4, got {max_order!r}")
        if not 1 <= max_order <= 4:
            raise ValueError(f"max_order must be in 1..4, got {max_order}")
        if form not in FORMS:
            raise ValueError(f"unknown form {form!r}; expected one of {FORMS}")
        if method not in METHODS:
            raise ValueError(f"unknown method {method!r}; expected one of {METHODS}")
        self._kin = TcpKinematics(plant, frame, method)
        self._compiled = True  # False selects the numpy reference (benchmarks, tests)
        n = self._kin.n
        self._limits = None
        if joint_limits is not None:
            lower, upper = (np.asarray(a, dtype=float) for a in joint_limits)
            if lower.shape != (n,) or upper.shape != (n,) or not np.all(lower < upper):
                raise ValueError(
                    f"joint_limits must be two ({n},) arrays with lower < upper, "
                    f"got {lower} and {upper}"
                )
            # Checked once here; the weights are then computed at every evaluation.
            joint_limit_weights(lower, lower, upper, limit_buffer, limit_floor)
            self._limits = (lower, upper, float(limit_buffer), float(limit_floor))
        m = 3 if task == "position" else 6
        self._n, self._m = n, m
        self._rows = TASKS[task]
        self._epsilon = epsilon
        self._order = int(max_order)
        self._form = form
        # All inputs side by side, [q | q' | q'' | q''' | Cartesian | null], so that one sum
        # checks them all; the views below are filled from the ports at each evaluation.
        K = self._order
        n_link = max(0, K - 2)
        ends = np.cumsum([2 * n, n_link * n, K * m, K * n])
        self._inputs = np.zeros(ends[-1])
        self._x_buf = self._inputs[: ends[0]]
        self._link_bufs = [self._inputs[(2 + k) * n : (3 + k) * n] for k in range(n_link)]
        self._rates = self._inputs[n : K * n].reshape(K - 1, n)  # q', ..., q^(K-1)
        self._cart_buf = self._inputs[ends[1] : ends[2]].reshape(K, m)
        self._null_buf = self._inputs[ends[2] :].reshape(K, n)
        self._q_buf = self._x_buf[:n]

        self._state = self.DeclareVectorInputPort("link_state", 2 * n)
        self._link = []
        if max_order >= 3:
            self._link.append(self.DeclareVectorInputPort("link_acceleration", n))
        if max_order >= 4:
            self._link.append(self.DeclareVectorInputPort("link_jerk", n))
        names = ORDER_NAMES[:max_order]
        self._cart = [self.DeclareVectorInputPort(f"cartesian_{o}", m) for o in names]
        self._null = [self.DeclareVectorInputPort(f"null_{o}", n) for o in names]
        self._link_pairs = list(zip(self._link_bufs, self._link, strict=True))
        self._cart_pairs = list(zip(list(self._cart_buf), self._cart, strict=True))
        self._null_pairs = list(zip(list(self._null_buf), self._null, strict=True))
        self._cache = self.DeclareCacheEntry(
            "joint_references",
            ValueProducer(
                allocate=AbstractValue.Make(np.zeros((max_order, n))).Clone, calc=self._calc
            ),
            {self.all_input_ports_ticket()},
        )
        self._out = [
            self.DeclareVectorOutputPort(
                f"joint_{o}_reference",
                n,
                lambda context, output, k=k: output.SetFromVector(self._cache.Eval(context)[k]),
                {self._cache.ticket()},
            )
            for k, o in enumerate(names)
        ]

    # -- computation ------------------------------------------------------------------------------

    def _calc(self, context: Context, value: AbstractValue) -> None:
        # The hot path: every input is read once into its buffer and checked by one sum.
        self._x_buf[:] = self._state.Eval(context)
        for buf, port in self._link_pairs:
            buf[:] = port.Eval(context)
        for buf, port in self._cart_pairs:
            buf[:] = port.Eval(context)
        connected = [p.HasValue(context) for p in self._null]
        has_null = all(connected)
        if has_null:
            for buf, port in self._null_pairs:
                buf[:] = port.Eval(context)
        elif any(connected):
            missing = [p.get_name() for p, c in zip(self._null, connected, strict=True) if not c]
            raise ValueError(
                f"JacobianReferenceMapper: null-space inputs {missing} are not connected"
            )
        else:
            self._null_buf[:] = 0.0
        if not math.isfinite(self._inputs.sum()):
            self._raise_if_not_finite(context, has_null)
        # J^(k) for k < K: J^(K-1) needs q' ... q^(K-1).
        J = self._kin.derivatives_unchecked(self._q_buf, self._rates)
        weights = None
        if self._limits is not None:
            weights = joint_limit_weights(self._q_buf, *self._limits)
        out = map_task_references(
            J,
            self._rows,
            self._cart_buf,
            self._null_buf if has_null else None,
            self._epsilon,
            self._form,
            weights,
            compiled=self._compiled,
        )
        value.set_value(out)

    def _raise_if_not_finite(self, context: Context, has_null: bool) -> None:
        """Name the input holding NaN or inf (a sum of finite inputs can overflow: carry on)."""
        ports = [self._state, *self._link, *self._cart, *(self._null if has_null else [])]
        for port in ports:
            if not np.all(np.isfinite(port.Eval(context))):
                raise ValueError(
                    f"JacobianReferenceMapper: input {port.get_name()!r} contains NaN or inf"
                )

    # -- accessors --------------------------------------------------------------------------------

    @property
    def num_joints(self) -> int:
        """n, the number of joint references."""
        return self._n

    @property
    def task_size(self) -> int:
        """m, 3 (position) or 6 (pose)."""
        return self._m

    def get_link_state_input_port(self) -> InputPort:
        return self._state

    def get_link_acceleration_input_port(self) -> InputPort:
        return self.GetInputPort("link_acceleration")

    def get_link_jerk_input_port(self) -> InputPort:
        return self.GetInputPort("link_jerk")

    def get_cartesian_velocity_input_port(self) -> InputPort:
        return self.GetInputPort("cartesian_velocity")

    def get_cartesian_acceleration_input_port(self) -> InputPort:
        return self.GetInputPort("cartesian_acceleration")

    def get_cartesian_jerk_input_port(self) -> InputPort:
        return self.GetInputPort("cartesian_jerk")

    def get_cartesian_snap_input_port(self) -> InputPort:
        return self.GetInputPort("cartesian_snap")

    def get_null_velocity_input_port(self) -> InputPort:
        return self.GetInputPort("null_velocity")

    def get_null_acceleration_input_port(self) -> InputPort:
        return self.GetInputPort("null_acceleration")

    def get_null_jerk_input_port(self) -> InputPort:
        return self.GetInputPort("null_jerk")

    def get_null_snap_input_port(self) -> InputPort:
        return self.GetInputPort("null_snap")

    def get_joint_velocity_reference_output_port(self) -> OutputPort:
        return self.GetOutputPort("joint_velocity_reference")

    def get_joint_acceleration_reference_output_port(self) -> OutputPort:
        return self.GetOutputPort("joint_acceleration_reference")

    def get_joint_jerk_reference_output_port(self) -> OutputPort:
        return self.GetOutputPort("joint_jerk_reference")

    def get_joint_snap_reference_output_port(self) -> OutputPort:
        return self.GetOutputPort("joint_snap_reference")


def _connect_by_name(
    builder: DiagramBuilder, source: System, dest: System, pairs: list[tuple[str, str]]
) -> None:
    for out_name, in_name in pairs:
        if source.HasOutputPort(out_name) and dest.HasInputPort(in_name):
            builder.Connect(source.GetOutputPort(out_name), dest.GetInputPort(in_name))


def AddJacobianReferenceMapper(
    builder: DiagramBuilder,
    arm_plant,
    task: str = "position",
    epsilon: float = DLS_EPSILON,
    max_order: int = 4,
    form: str = "thesis",
    references: System | None = None,
    null_space: System | None = None,
    link_derivatives: System | None = None,
    controller: System | None = None,
    name: str = "jacobian_reference_mapper",
    avoid_joint_limits: bool = False,
    limit_floor: float = JOINT_LIMIT_WEIGHT_FLOOR,
) -> JacobianReferenceMapper:
    """Add a :class:`JacobianReferenceMapper` for an arm and connect what is given.

    Parameters
    ----------
    builder : DiagramBuilder
        The diagram builder holding ``arm_plant.plant``.
    arm_plant
        An ``ArmPlant`` (``diagrams.arm``): its ``plant`` and
        ``tcp_frame`` are used; the plant's state output is connected to
        ``link_state``.
    task, epsilon, max_order, form
        As in :class:`JacobianReferenceMapper`.
    references : System, optional
        System with outputs ``velocity``,
        ``acceleration``, ``jerk``, ``snap`` (SedsSystem, RampUpScaler),
        connected to ``cartesian_*``.
    null_space : System, optional
        System with outputs ``null_*`` (NullSpacePD).
    link_derivatives : System, optional
        System with outputs ``link_acceleration``
        and ``link_jerk``.
    controller : System, optional
        System with inputs ``joint_*_reference``
        (EspController), fed from the mapper's outputs.
    name : str
        The system's name in the diagram.
    avoid_joint_limits : bool
        Weight the joints by their distance to the
        plant's position limits (``joint_limits`` of the mapper).
    limit_floor : float
        The weights' value at a limit (the mapper's ``limit_floor``).

    Returns
    -------
    JacobianReferenceMapper
        The added mapper.
    """
    plant = arm_plant.plant
    limits = None
    if avoid_joint_limits:
        limits = (plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits())
    mapper = builder.AddSystem(
        JacobianReferenceMapper(
            plant,
            arm_plant.tcp_frame,
            task,
            epsilon,
            max_order,
            form,
            joint_limits=limits,
            limit_floor=limit_floor,
        )
    )
    mapper.set_name(name)
    builder.Connect(plant.get_state_output_port(), mapper.get_link_state_input_port())
    orders = ORDER_NAMES[:max_order]
    if references is not None:
        _connect_by_name(builder, references, mapper, [(o, f"cartesian_{o}") for o in orders])
    if null_space is not None:
        _connect_by_name(builder, null_space, mapper, [(f"null_{o}", f"null_{o}") for o in orders])
    if link_derivatives is not None:
        _connect_by_name(
            builder, link_derivatives, mapper, [("link_acceleration",) * 2, ("link_jerk",) * 2]
        )
    if controller is not None:
        names = [f"joint_{o}_reference" for o in orders]
        _connect_by_name(builder, mapper, controller, [(s, s) for s in names])
    return mapper
