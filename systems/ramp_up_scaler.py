"""RampUpScaler: reference signals scaled up gently at the start of a motion, (5.10).

::

                    ┌──────────────┐
        velocity ──►│              ├──► velocity
    acceleration ──►│ RampUpScaler ├──► acceleration
            jerk ──►│              ├──► jerk
            snap ──►│              ├──► snap
                    └──────────────┘

Every port has ``size`` elements (any units; the scaler is unit-free).  Output
of order k is ``psi_k(t) * input_k`` with ``psi_k(t) = min(1, rho_k (t -
start_time))`` (5.10), and 0 before ``start_time``.  The thesis's rates are
rho = 6, 20, 50 1/s for velocity, acceleration, jerk; snap uses
``seds_drake.core.constants.RAMP_UP_RATES[3]``.  Only the first ``n_orders`` ports
are declared.

The motion generator is purely state dependent, so at t = 0 it would demand
its full speed at once; the ramp avoids saturating the motors (thesis 5.2.1).
Note that the scaled signals are not derivatives of each other during the
ramp: each order is scaled by its own psi, as in the thesis.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from pydrake.systems.framework import (
    Context,
    DiagramBuilder,
    InputPort,
    LeafSystem,
    OutputPort,
)

from seds_drake.core.constants import ORDER_NAMES, RAMP_UP_RATES
from seds_drake.core.validation import as_array, as_int, as_number, as_per_joint, require_finite

__all__ = ["RampUpScaler", "AddRampUpScaler", "ramp_up_factor"]


def ramp_up_factor(t: float, rate: float, start_time: float = 0.0) -> float:
    """``psi(t) = min(1, rate (t - start_time))``, clipped at 0 before the start (5.10).

    Parameters
    ----------
    t : float
        Time, s.
    rate : float
        rho, 1/s, > 0.
    start_time : float
        Time at which psi starts rising from 0, s.

    Returns
    -------
    float in [0, 1]
    """
    return min(1.0, max(0.0, rate * (t - start_time)))


class RampUpScaler(LeafSystem):
    """Scale velocity...snap references by psi_k(t) = min(1, rho_k (t - start_time)), (5.10).

    Parameters
    ----------
    size : int
        Number of elements of each signal (>= 1).
    rates : Sequence[float]
        rho per order, 1/s, each > 0 and finite; at least ``n_orders``.
    start_time : float
        Time at which the ramp starts, s (finite).
    n_orders : int
        Number of orders passed through, 1 (velocity) to 4 (snap).

    Ports: see the module docstring.
    """

    def __init__(
        self,
        size: int,
        rates: Sequence[float] = RAMP_UP_RATES,
        start_time: float = 0.0,
        n_orders: int = 4,
    ) -> None:
        super().__init__()
        size = as_int(size, "size", minimum=1)
        n_orders = as_int(n_orders, "n_orders", minimum=1, maximum=4)
        rates = as_array(rates, "rates", finite=False).ravel()
        if rates.size < n_orders:
            raise ValueError(f"need {n_orders} rates, got {rates.size}")
        self._rates = as_per_joint(rates[:n_orders], n_orders, "rates", positive=True)
        self._start = as_number(start_time, "start_time")
        self._size = size
        self._inputs = [
            self.DeclareVectorInputPort(name, self._size) for name in ORDER_NAMES[:n_orders]
        ]
        self._outputs = [
            self.DeclareVectorOutputPort(
                name,
                self._size,
                lambda context, output, k=k: output.SetFromVector(self._scaled(context, k)),
                {self.time_ticket(), self._inputs[k].ticket()},
            )
            for k, name in enumerate(ORDER_NAMES[:n_orders])
        ]

    def _scaled(self, context: Context, k: int) -> np.ndarray:
        value = require_finite(
            self._inputs[k].Eval(context), f"RampUpScaler: input {ORDER_NAMES[k]!r}"
        )
        return ramp_up_factor(context.get_time(), self._rates[k], self._start) * value

    @property
    def rates(self) -> np.ndarray:
        """rho per declared order, 1/s."""
        return self._rates.copy()

    def ramp_up_factors(self, t: float) -> np.ndarray:
        """psi_k(t) for each declared order, shape (n_orders,)."""
        return np.array([ramp_up_factor(t, r, self._start) for r in self._rates])

    def get_velocity_input_port(self) -> InputPort:
        return self.GetInputPort("velocity")

    def get_acceleration_input_port(self) -> InputPort:
        return self.GetInputPort("acceleration")

    def get_jerk_input_port(self) -> InputPort:
        return self.GetInputPort("jerk")

    def get_snap_input_port(self) -> InputPort:
        return self.GetInputPort("snap")

    def get_velocity_output_port(self) -> OutputPort:
        return self.GetOutputPort("velocity")

    def get_acceleration_output_port(self) -> OutputPort:
        return self.GetOutputPort("acceleration")

    def get_jerk_output_port(self) -> OutputPort:
        return self.GetOutputPort("jerk")

    def get_snap_output_port(self) -> OutputPort:
        return self.GetOutputPort("snap")


def AddRampUpScaler(
    builder: DiagramBuilder,
    size: int,
    rates: Sequence[float] = RAMP_UP_RATES,
    start_time: float = 0.0,
    n_orders: int = 4,
    sources: Sequence[OutputPort] | None = None,
    name: str = "ramp_up_scaler",
) -> RampUpScaler:
    """Add a :class:`RampUpScaler` and connect the given source ports to its inputs in order.

    Parameters
    ----------
    builder : DiagramBuilder
        The diagram builder.
    size, rates, start_time, n_orders
        As in :class:`RampUpScaler`.
    sources : Sequence[OutputPort], optional
        Output ports (velocity, acceleration, ...; at most
        ``n_orders``), e.g. a SedsSystem's, connected to the inputs.
    name : str
        The system's name in the diagram.

    Returns
    -------
    RampUpScaler
        The added scaler.
    """
    scaler = builder.AddSystem(RampUpScaler(size, rates, start_time, n_orders))
    scaler.set_name(name)
    if sources is not None:
        if len(sources) > n_orders:
            raise ValueError(f"{len(sources)} source ports for {n_orders} orders")
        for port, name_k in zip(sources, ORDER_NAMES, strict=False):
            builder.Connect(port, scaler.GetInputPort(name_k))
    return scaler
