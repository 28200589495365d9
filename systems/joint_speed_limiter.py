"""JointSpeedLimiter: joint references slowed so that each joint stays below its speed limit.

::

                                  ┌───────────────────┐
     joint_velocity_reference ───►│                   ├──► joint_velocity_reference
 joint_acceleration_reference ───►│ JointSpeedLimiter ├──► joint_acceleration_reference
         joint_jerk_reference ───►│                   ├──► joint_jerk_reference
         joint_snap_reference ───►│                   ├──► joint_snap_reference
                                  └───────────────────┘

Every port has n elements (rad/s, rad/s^2, ...); only the first ``n_orders``
are declared.  The input orders are q', .., q^(k) of a joint reference curve
(the mapper's outputs); the outputs are the same curve slowed by the time
scaling of :func:`seds_drake.ds.speed_limit.joint_speed_limited_references`, so
that ``sum_i (q'_i / limit_i)^2 < 1``, and each output order is the exact time
derivative of the one below.  Output k depends on inputs 1..k only.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike
from pydrake.systems.framework import Context, DiagramBuilder, LeafSystem

from seds_drake.core.constants import ORDER_NAMES
from seds_drake.core.validation import as_int, require_finite
from seds_drake.ds.speed_limit import check_joint_speed_limits, joint_speed_limited_references

__all__ = ["AddJointSpeedLimiter", "JointSpeedLimiter"]


class JointSpeedLimiter(LeafSystem):
    """Time-scale joint references to per-joint speed limits (module docstring).

    Parameters
    ----------
    limits : array_like
        Per-joint speed limits, rad/s (n,), each > 0 and finite.
    n_orders : int
        Number of reference orders, 1 (velocity) to 4 (snap).
    """

    def __init__(self, limits: ArrayLike, n_orders: int = 3) -> None:
        super().__init__()
        limits = np.asarray(limits, dtype=float).ravel()
        self._limits = check_joint_speed_limits(limits, limits.size)
        self.n = n = self._limits.size
        n_orders = as_int(n_orders, "n_orders", minimum=1, maximum=4)
        self._inputs = [
            self.DeclareVectorInputPort(f"joint_{name}_reference", n)
            for name in ORDER_NAMES[:n_orders]
        ]
        for k, name in enumerate(ORDER_NAMES[:n_orders]):
            self.DeclareVectorOutputPort(
                f"joint_{name}_reference",
                n,
                lambda context, output, k=k: output.SetFromVector(self._order(context, k)),
                {port.ticket() for port in self._inputs[: k + 1]},
            )

    @property
    def limits(self) -> np.ndarray:
        """The per-joint speed limits, rad/s."""
        return self._limits.copy()

    def _order(self, context: Context, k: int) -> np.ndarray:
        refs = np.array(
            [
                require_finite(port.Eval(context), f"JointSpeedLimiter: {port.get_name()}")
                for port in self._inputs[: k + 1]
            ]
        )
        return joint_speed_limited_references(refs, self._limits)[k]


def AddJointSpeedLimiter(  # noqa: N802
    builder: DiagramBuilder,
    limits: ArrayLike,
    n_orders: int = 3,
    sources=None,
    name: str = "joint_speed_limiter",
) -> JointSpeedLimiter:
    """Add a :class:`JointSpeedLimiter`; ``sources`` (velocity, acceleration, ... output
    ports, at most ``n_orders``) are connected to its inputs in order."""
    limiter = builder.AddNamedSystem(name, JointSpeedLimiter(limits, n_orders))
    if sources is not None:
        if len(sources) > n_orders:
            raise ValueError(f"{len(sources)} source ports for {n_orders} orders")
        for port, order in zip(sources, ORDER_NAMES, strict=False):
            builder.Connect(port, limiter.GetInputPort(f"joint_{order}_reference"))
    return limiter
