"""LinkClearanceSystem: the links' clearance velocity and its derivatives added to the PD's.

::

                                ┌──────────────────────┐
                 link_state ───►│                      │
          link_acceleration ───►│                      │
                  link_jerk ───►│ LinkClearanceSystem  ├──► null_velocity, null_acceleration,
   pd_null_velocity, ... (n) ──►│                      │    null_jerk[, null_snap]  (n each)
                                └──────────────────────┘

``null_<order> = pd_null_<order> + d^k/dt^k q'_c``: the clearance velocity
``q'_c = k sum_so phi(d_so) J_s^T n_so`` of :mod:`seds_drake.control.link_clearance`
and its time derivatives along the measured motion (five-point stencils on the
polynomial ``q + q' tau + q'' tau^2 / 2 + q''' tau^3 / 6``,
docs/design/link-clearance.md), by the same compiled kernel as the fast tick
(:func:`seds_drake.kernels.link_clearance.clearance_derivatives`, on the plant's
chain parameters).  It sits between NullSpacePD and the mapper (or the
null-space ramp-up).  :meth:`LinkClearanceSystem.reference_velocity` is the
independent numpy path on Drake's point positions and Jacobians.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.framework import (
    Context,
    DiagramBuilder,
    LeafSystem,
    OutputPort,
    ValueProducer,
)

from seds_drake.arm.dynamics import ChainDynamics
from seds_drake.control.link_clearance import LinkClearance, clearance_velocity
from seds_drake.core.constants import ORDER_NAMES
from seds_drake.core.validation import as_int, require_finite
from seds_drake.kernels.link_clearance import clearance_derivatives

__all__ = ["AddLinkClearance", "LinkClearanceSystem"]


class LinkClearanceSystem(LeafSystem):
    """Adds the link-clearance velocity and its derivatives to the null-space PD's outputs.

    Parameters
    ----------
    plant : MultibodyPlant
        The arm's finalized plant (its chain joints carry the spheres' rows).
    task : LinkClearance
        Spheres, obstacles and gains.
    orders : {1, 2, 3, 4}
        Null-space orders passed through (velocity, acceleration, jerk, snap).

    Ports: see the module docstring.
    """

    def __init__(self, plant: MultibodyPlant, task: LinkClearance, orders: int = 3) -> None:
        super().__init__()
        if not isinstance(task, LinkClearance):
            raise ValueError(f"task must be a LinkClearance, got {type(task).__name__}")
        orders = as_int(orders, "orders", minimum=1, maximum=4)
        chain = ChainDynamics(plant)
        n = plant.num_velocities()
        self._plant = plant
        # A scratch context for reference_velocity's kinematics (set from its argument).
        self._plant_context = plant.CreateDefaultContext()
        self._task = task
        self._chain = chain.packed()[:2]
        self._frames = [plant.GetJointByName(name).frame_on_child() for name in chain.joint_names]
        self._n, self._orders = n, orders
        self._state = self.DeclareVectorInputPort("link_state", 2 * n)
        self._acc = self.DeclareVectorInputPort("link_acceleration", n)
        self._jerk = self.DeclareVectorInputPort("link_jerk", n)
        self._null = [
            self.DeclareVectorInputPort(f"pd_null_{name}", n) for name in ORDER_NAMES[:orders]
        ]
        self._cache = self.DeclareCacheEntry(
            "clearance",
            ValueProducer(
                allocate=lambda: AbstractValue.Make(np.zeros((orders, n))),
                calc=self._calc_clearance,
            ),
            prerequisites_of_calc={self._state.ticket(), self._acc.ticket(), self._jerk.ticket()},
        )
        self._outputs = [
            self.DeclareVectorOutputPort(
                f"null_{name}",
                n,
                lambda c, out, k=k: out.SetFromVector(self._calc(c, k)),
                {self._cache.ticket(), self._null[k].ticket()},
            )
            for k, name in enumerate(ORDER_NAMES[:orders])
        ]

    def _calc_clearance(self, context: Context, value) -> None:
        x = require_finite(self._state.Eval(context), "LinkClearanceSystem: link_state")
        n = self._n
        rates = np.empty((3, n))
        rates[0] = x[n:]
        rates[1] = require_finite(self._acc.Eval(context), "LinkClearanceSystem: link_acceleration")
        rates[2] = require_finite(self._jerk.Eval(context), "LinkClearanceSystem: link_jerk")
        out = np.zeros((self._orders, n))
        t = self._task
        clearance_derivatives(
            *self._chain, np.ascontiguousarray(x[:n]), rates, self._orders,
            t.spheres, t.obstacles, t.gain, t.influence_m, t.step_s, out,
        )  # fmt: skip
        value.set_value(out)

    def _calc(self, context: Context, k: int) -> np.ndarray:
        port = self._null[k]
        null = require_finite(port.Eval(context), f"LinkClearanceSystem: {port.get_name()}")
        return null + self._cache.Eval(context)[k]

    def reference_velocity(self, q: np.ndarray) -> np.ndarray:
        """q'_c (n,) at ``q`` by the numpy path on Drake's kinematics (the kernel's reference)."""
        plant, pc = self._plant, self._plant_context
        plant.SetPositions(pc, np.asarray(q, dtype=float))
        world = plant.world_frame()
        spheres = self._task.spheres
        positions = np.empty((len(spheres), 3))
        jacobians = np.empty((len(spheres), 3, self._n))
        for s, row in enumerate(spheres):
            frame = self._frames[int(row[0])]
            point = row[1:4]
            positions[s] = plant.CalcPointsPositions(pc, frame, point.reshape(3, 1), world)[:, 0]
            jacobians[s] = plant.CalcJacobianTranslationalVelocity(
                pc, JacobianWrtVariable.kV, frame, point, world, world
            )
        return clearance_velocity(self._task, positions, jacobians)

    def reference_positions(self, q: np.ndarray) -> np.ndarray:
        """The spheres' centres (S, 3) at ``q``, world frame, by Drake's kinematics."""
        plant, pc = self._plant, self._plant_context
        plant.SetPositions(pc, np.asarray(q, dtype=float))
        world = plant.world_frame()
        return np.array([
            plant.CalcPointsPositions(pc, self._frames[int(r[0])], r[1:4].reshape(3, 1),
                                      world)[:, 0]
            for r in self._task.spheres
        ]).reshape(-1, 3)

    def get_link_state_input_port(self):
        return self._state

    def get_null_velocity_output_port(self) -> OutputPort:
        return self._outputs[0]


def AddLinkClearance(
    builder: DiagramBuilder,
    arm_plant,
    task: LinkClearance,
    pd_outputs,
    link_derivatives,
    name: str = "link_clearance",
) -> LinkClearanceSystem:
    """Add a :class:`LinkClearanceSystem` after the PD outputs ``pd_outputs`` (one per order).

    ``link_derivatives`` is the system with the ``link_acceleration`` and
    ``link_jerk`` outputs (LinkDerivativeEstimator).
    """
    plant = arm_plant.plant
    system = builder.AddSystem(LinkClearanceSystem(plant, task, orders=len(pd_outputs)))
    system.set_name(name)
    builder.Connect(plant.get_state_output_port(), system.get_link_state_input_port())
    for port in ("link_acceleration", "link_jerk"):
        builder.Connect(link_derivatives.GetOutputPort(port), system.GetInputPort(port))
    for source, order in zip(pd_outputs, ORDER_NAMES, strict=False):
        builder.Connect(source, system.GetInputPort(f"pd_null_{order}"))
    return system
