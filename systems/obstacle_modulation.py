"""ObstacleModulationSystem: a SEDS reference modulated around obstacles, with its derivatives.

::

                          ┌─────────────────────────┐
             position ───►│                         ├──► velocity      (3, m/s)
      target_position ───►│ ObstacleModulationSystem├──► acceleration  (3, m/s^2)
                          │                         ├──► jerk          (3, m/s^3)
                          │                         ├──► snap          (3, m/s^4)
                          └─────────────────────────┘

A drop-in for :class:`~seds_drake.systems.seds_system.SedsSystem` with the same
ports and the same ``scale`` parameter: the outputs are the exact time
derivatives of the modulated flow ``M(xi) F(xi)`` of
:mod:`seds_drake.ds.modulation` along its own paths, ``F`` being the scaled
SEDS flow; with ``max_speed`` the modulated flow is slowed by the speed limit's
time scaling, ``sigma(|M F|) M F``, which keeps its paths and its speed below
``max_speed``.  The obstacles are in the same (robot = world) frame as the
positions; the model is evaluated at
``xi = position - target_position + model.attractor_`` and the obstacles are
shifted alike, so a moved target keeps the obstacles where they are.

Its input is the position, not the unmodulated derivatives: the modulated
path is not F's path, so the derivatives of F along F's flow (SedsSystem's
outputs) do not determine those of ``M F`` along its own; the flow is
evaluated on the modulated path's Taylor series instead.

A target inside a grown obstacle (Gamma <= 1) raises a ValueError naming the
obstacle when the outputs are evaluated.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import (
    Context,
    DiagramBuilder,
)
from seds_drake.systems.seds_system import FlowReferenceSystem

from seds_drake.core.validation import require_stable_model
from seds_drake.ds.modulation import DEFAULT_GAMMA_CUTOFF, ModulatedSEDS
from seds_drake.ds.obstacles import ObstacleField
from seds_drake.ds.seds import SEDS
from seds_drake.ds.speed_limit import SpeedLimitedSEDS, check_max_speed

__all__ = ["AddObstacleModulationSystem", "ObstacleModulationSystem"]


class ObstacleModulationSystem(FlowReferenceSystem):
    """Reference signals of a SEDS flow modulated around obstacles, as a Drake system.

    Parameters
    ----------
    model : SEDS
        A stable SEDS model with d = 3.
    obstacles : ObstacleField
        An :class:`~seds_drake.ds.obstacles.ObstacleField` (grown by
        the TCP radius plus the margin), robot frame.
    scale : float
        Default speed factor s (finite, > 0), the numeric parameter "scale".
    max_order : int
        Highest derivative output, 1 (velocity) to 4 (snap).
    max_speed : float, optional
        Bound on the speed (m/s) of the modulated flow, by the time
        scaling of :mod:`seds_drake.ds.speed_limit` applied after the
        modulation; None for none.
    rho, gamma_cutoff, allow_overlap
        As for :class:`~seds_drake.ds.modulation.ModulatedSEDS`.
    surface_speed : float, optional
        The speed limit on a grown surface, m/s, blended to ``max_speed`` at the
        cutoff (:class:`~seds_drake.ds.modulation.ModulatedSEDS`); None for the
        constant ``max_speed``.
    target : array of shape (3,), optional
        A target position checked at construction (not inside a grown
        obstacle); None (default) checks it only when the outputs are
        evaluated.

    Ports: inputs ``position`` and ``target_position`` (3 each); outputs
    ``velocity``, ``acceleration``, ``jerk``, ``snap`` (3 each, up to ``max_order``).
    """

    def __init__(
        self,
        model: SEDS,
        obstacles: ObstacleField,
        scale: float = 1.0,
        max_order: int = 4,
        max_speed: float | None = None,
        rho: float = 1.0,
        gamma_cutoff: float = DEFAULT_GAMMA_CUTOFF,
        allow_overlap: bool = False,
        target=None,
        surface_speed: float | None = None,
    ) -> None:
        super().__init__()
        if not isinstance(model, SEDS):
            raise ValueError(
                f"ObstacleModulationSystem needs a SEDS model with parameters, got "
                f"{type(model).__name__}"
            )
        require_stable_model(model)
        limit = check_max_speed(max_speed)
        self._max_speed = None if math.isinf(limit) else limit
        flow_model = model if self._max_speed is None else SpeedLimitedSEDS(model, limit)
        nominal = np.asarray(model.attractor_ if target is None else target, dtype=float)
        self._flow = ModulatedSEDS(
            flow_model, obstacles, nominal, rho=rho, gamma_cutoff=gamma_cutoff,
            allow_overlap=allow_overlap, check_target=target is not None,
            surface_speed=surface_speed,
        )  # fmt: skip
        self._offset = np.array(model.attractor_, dtype=float)
        self._declare_flow_ports(3, scale, max_order, "modulated_derivatives")

    def _calc_derivatives(self, context: Context, value: AbstractValue) -> None:
        position = self._position.Eval(context)
        target = self._target.Eval(context)
        if not (np.all(np.isfinite(position)) and np.all(np.isfinite(target))):
            raise ValueError(
                f"ObstacleModulationSystem: position {position} or target {target} is not finite"
            )
        reason = self._flow.field.inside(target, "target")
        if reason is not None:
            raise ValueError(reason)
        xi = position - target + self._offset
        scale = context.get_numeric_parameter(self._scale_index).GetAtIndex(0)
        packed = self._flow.shifted(target)
        value.set_value(self._flow.point_derivatives(xi, packed, self._order, scale))

    @property
    def flow(self) -> ModulatedSEDS:
        """The modulated flow (obstacles, rho, cutoff)."""
        return self._flow


def AddObstacleModulationSystem(
    builder: DiagramBuilder,
    model: SEDS,
    obstacles: ObstacleField,
    name: str = "obstacle_modulation",
    **kwargs,
) -> ObstacleModulationSystem:
    """Add an :class:`ObstacleModulationSystem` named ``name`` (ports unconnected)."""
    system = builder.AddSystem(ObstacleModulationSystem(model, obstacles, **kwargs))
    system.set_name(name)
    return system
