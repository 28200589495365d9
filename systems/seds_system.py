"""SedsSystem: Cartesian reference velocity, acceleration, jerk and snap from a SEDS model.

::

                          ┌────────────┐
             position ───►│            ├──► velocity      (d, m/s)
      target_position ───►│ SedsSystem ├──► acceleration  (d, m/s^2)
                          │            ├──► jerk          (d, m/s^3)
                          │            ├──► snap          (d, m/s^4)
                          └────────────┘

Both inputs are in the same (world) frame.  The model is evaluated at
``xi = position - target_position + model.attractor_``, so the flow converges
to the target; the outputs are the time derivatives of the scaled DS
``s f(xi)`` along its own flow, (4.4), (4.21)-(4.27), (4.32), which scale as
``s**n`` (the speed factor s > 0 is a numeric parameter of the context).  Only
the outputs up to ``max_order`` are declared.  All outputs come from one
:meth:`SEDS.derivatives` evaluation cached per context.  The model must pass
its stability check (:meth:`SEDS.require_stable`).

With ``max_speed`` set, the outputs are those of the speed-limited flow
``sigma(xi) s f(xi)`` of :mod:`seds_drake.ds.speed_limit` instead: the speed
stays below ``max_speed`` and the higher outputs are its exact time
derivatives.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import (
    BasicVector,
    Context,
    DiagramBuilder,
    InputPort,
    LeafSystem,
    OutputPort,
    ValueProducer,
)

from seds_drake.core.constants import ORDER_NAMES
from seds_drake.core.validation import as_int, as_scale, require_stable_model
from seds_drake.ds.seds import SEDS
from seds_drake.ds.speed_limit import (
    bounded_derivatives,
    check_limit,
    check_max_speed,
    speed_limited_derivatives,
)

__all__ = ["AddSedsSystem", "FlowReferenceSystem", "SedsSystem"]


class FlowReferenceSystem(LeafSystem):
    """The ports, the ``scale`` parameter and the accessors of a Cartesian reference flow.

    The base of :class:`SedsSystem` and
    :class:`~seds_drake.systems.obstacle_modulation.ObstacleModulationSystem`: inputs
    ``position`` and ``target_position``, a numeric parameter ``scale`` and outputs
    ``velocity`` ... up to ``max_order``, all read from one cache entry that a subclass fills
    in ``_calc_derivatives(context, value)`` with an array of shape (max_order, d).
    """

    def _declare_flow_ports(self, d: int, scale: float, max_order: int, cache: str) -> None:
        self._order = as_int(max_order, "max_order", minimum=1, maximum=4)
        scale = as_scale(scale)
        self._position = self.DeclareVectorInputPort("position", d)
        self._target = self.DeclareVectorInputPort("target_position", d)
        self._scale_index = self.DeclareNumericParameter(BasicVector([scale]))
        order = self._order
        self._cache = self.DeclareCacheEntry(
            cache,
            ValueProducer(
                allocate=lambda: AbstractValue.Make(np.zeros((order, d))),
                calc=self._calc_derivatives,
            ),
            prerequisites_of_calc={self.all_input_ports_ticket(), self.all_parameters_ticket()},
        )
        self._outputs: list[OutputPort] = []
        for n in range(self._order):
            port = self.DeclareVectorOutputPort(
                ORDER_NAMES[n],
                d,
                lambda context, output, n=n: output.SetFromVector(self._cache.Eval(context)[n]),
                prerequisites_of_calc={self._cache.ticket()},
            )
            self._outputs.append(port)

    def _calc_derivatives(self, context: Context, value: AbstractValue) -> None:
        raise NotImplementedError

    # ------------------------------------------------------------ parameters

    @property
    def max_order(self) -> int:
        return self._order

    @property
    def max_speed(self) -> float | None:
        """The speed bound (m/s), or None for the unlimited flow."""
        return self._max_speed

    def get_scale(self, context: Context) -> float:
        """The speed factor s stored in ``context``."""
        return context.get_numeric_parameter(self._scale_index).GetAtIndex(0)

    def set_scale(self, context: Context, scale: float) -> None:
        """Set the speed factor s (finite, > 0) in ``context``."""
        scale = as_scale(scale)
        context.get_mutable_numeric_parameter(self._scale_index).SetAtIndex(0, scale)

    # ----------------------------------------------------------------- ports

    def get_position_input_port(self) -> InputPort:
        return self._position

    def get_target_position_input_port(self) -> InputPort:
        return self._target

    def _output(self, n: int) -> OutputPort:
        if n > self._order:
            raise ValueError(
                f"this {type(self).__name__} has outputs up to order {self._order}; "
                f"{ORDER_NAMES[n - 1]!r} needs max_order >= {n}"
            )
        return self._outputs[n - 1]

    def get_velocity_output_port(self) -> OutputPort:
        return self._output(1)

    def get_acceleration_output_port(self) -> OutputPort:
        return self._output(2)

    def get_jerk_output_port(self) -> OutputPort:
        return self._output(3)

    def get_snap_output_port(self) -> OutputPort:
        return self._output(4)


class SedsSystem(FlowReferenceSystem):
    """Reference signals of a learned SEDS motion generator, as a Drake system.

    Parameters
    ----------
    model : SEDS
        A SEDS model with parameters (fitted, from a GMM, or loaded)
        that satisfies the stability conditions (4.6).
    scale : float
        Default speed factor s (finite, > 0); stored as the numeric
        parameter "scale" of each context (see :meth:`set_scale`).
    max_order : int
        Highest derivative output, 1 (velocity only) to 4 (snap).
    max_speed : float, optional
        Bound on the speed of the velocity output (m/s, > 0) by
        the time scaling of :mod:`seds_drake.ds.speed_limit`; None (default)
        for the unlimited flow.
    max_acceleration, max_jerk : float, optional
        Bounds (m/s^2, m/s^3) of the frozen acceleration and jerk beside
        ``max_speed`` (:func:`seds_drake.ds.speed_limit.bounded_derivatives`);
        None (default) for none.

    Ports: inputs ``position`` and ``target_position`` (d each); outputs
    ``velocity``, ``acceleration``, ``jerk``, ``snap`` (d each, up to
    ``max_order``).
    """

    def __init__(
        self, model: SEDS, scale: float = 1.0, max_order: int = 4, max_speed: float | None = None,
        max_acceleration: float | None = None, max_jerk: float | None = None,
    ) -> None:
        super().__init__()
        if not isinstance(model, SEDS):
            raise ValueError(
                f"SedsSystem needs a SEDS model with parameters, got {type(model).__name__}"
            )
        require_stable_model(model)
        max_speed = check_max_speed(max_speed)
        self._max_speed = None if math.isinf(max_speed) else max_speed
        self._bounds = (check_limit(max_acceleration, "max_acceleration"),
                        check_limit(max_jerk, "max_jerk"))
        if math.isinf(self._bounds[0]) and math.isinf(self._bounds[1]):
            self._bounds = None
        self._model = model
        d = model.n_features_in_
        self._dim = d
        self._offset = np.array(model.attractor_, dtype=float)
        self._declare_flow_ports(d, scale, max_order, "seds_derivatives")

    # ------------------------------------------------------------- computing

    def _calc_derivatives(self, context: Context, value: AbstractValue) -> None:
        xi = self._position.Eval(context) - self._target.Eval(context) + self._offset
        scale = context.get_numeric_parameter(self._scale_index).GetAtIndex(0)
        # derivatives() validates xi (NaN inputs raise ValueError naming the problem).
        if self._bounds is not None:
            value.set_value(bounded_derivatives(
                self._model, xi, self._order, scale, self._max_speed, *self._bounds))
        elif self._max_speed is None:
            value.set_value(self._model.derivatives(xi, self._order, scale))
        else:
            value.set_value(
                speed_limited_derivatives(self._model, xi, self._order, scale, self._max_speed)
            )

    @property
    def model(self) -> SEDS:
        return self._model


def AddSedsSystem(
    builder: DiagramBuilder,
    model: SEDS,
    scale: float = 1.0,
    max_order: int = 4,
    name: str = "seds",
    max_speed: float | None = None,
    max_acceleration: float | None = None,
    max_jerk: float | None = None,
) -> SedsSystem:
    """Add a :class:`SedsSystem` named ``name`` to ``builder`` and return it (ports unconnected)."""
    system = builder.AddSystem(
        SedsSystem(model, scale=scale, max_order=max_order, max_speed=max_speed,
                   max_acceleration=max_acceleration, max_jerk=max_jerk)
    )
    system.set_name(name)
    return system
