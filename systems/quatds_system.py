"""QuatDSSystem: desired angular velocity of a QuatDS orientation motion generator.

::

                             ┌──────────────┐
              orientation ──►│              │
                             │ QuatDSSystem ├──► angular_velocity  (3, rad/s)
       target_orientation ──►│              │
                             └──────────────┘

Inputs are unit quaternions ``(w, x, y, z)`` (scalar first, like Drake's
``Quaternion``) of the TCP and of the goal, both relative to the world frame.
They are normalised on every evaluation (so a slightly drifting quaternion
from an integrator is fine); a zero or NaN input raises ``ValueError``.  The
model must pass its stability check (:meth:`QuatDS.require_stable`).
``q`` and ``-q`` give the same output.

The output is the angular velocity of Algorithm 1 (thesis 4.5.2), expressed
in the **world** frame by default (``omega_W = R_WB(q) omega_B``, what
``MultibodyPlant`` spatial velocities use) or in the TCP **body** frame with
``frame="body"`` (Algorithm 1 as written).  The target may change at run
time: the model is evaluated relative to it without retraining (see
:mod:`seds_drake.ds.quatds`).  If ``target_orientation`` is left unconnected the
model's learned ``attractor_`` is the goal.  The output is direct
feedthrough of both inputs and has no state.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import (
    BasicVector,
    Context,
    DiagramBuilder,
    InputPort,
    LeafSystem,
    OutputPort,
)

from seds_drake.core.validation import (
    UNIT_QUATERNION_TOLERANCE,
    as_choice,
    as_unit_quaternions,
    require_stable_model,
)
from seds_drake.ds.quatds import QuatDS

__all__ = ["QuatDSSystem", "AddQuatDSSystem"]

_FRAMES = ("world", "body")


def _quaternion(value: np.ndarray, name: str) -> np.ndarray:
    """One (4,) input of any non-zero norm (an integrated quaternion drifts off the sphere).

    It is normalised only when its norm is off by more than the unit tolerance:
    the model's compiled path normalises its inputs itself, so a unit quaternion
    passes unchanged (and the fast controller computes bit for bit what this
    system does).
    """
    q = as_unit_quaternions(value, name, normalize=False, tol=np.inf)
    norm = float(np.sqrt(q @ q))
    return q if abs(norm - 1.0) <= UNIT_QUATERNION_TOLERANCE else q / norm


class QuatDSSystem(LeafSystem):
    """Angular-velocity reference of a learned QuatDS, as a Drake system.

    Parameters
    ----------
    model : QuatDS
        A fitted (or loaded) :class:`~seds_drake.ds.quatds.QuatDS` that
        passes its stability check.
    frame : str
        ``"world"`` (default) or ``"body"``: the frame of the output.

    Ports: inputs ``orientation`` (4) and ``target_orientation`` (4, optional);
    output ``angular_velocity`` (3, rad/s).
    """

    def __init__(self, model: QuatDS, frame: str = "world") -> None:
        super().__init__()
        if not isinstance(model, QuatDS):
            raise ValueError(
                f"QuatDSSystem needs a fitted or loaded QuatDS model, got {type(model).__name__}"
            )
        require_stable_model(model)
        as_choice(frame, _FRAMES, "frame")
        self._model = model
        self._frame = frame
        self._orientation = self.DeclareVectorInputPort("orientation", 4)
        self._target = self.DeclareVectorInputPort("target_orientation", 4)
        self._omega = self.DeclareVectorOutputPort(
            "angular_velocity",
            3,
            self._calc_angular_velocity,
            prerequisites_of_calc={self.all_input_ports_ticket()},
        )

    @property
    def model(self) -> QuatDS:
        return self._model

    @property
    def frame(self) -> str:
        return self._frame

    def get_orientation_input_port(self) -> InputPort:
        return self._orientation

    def get_target_orientation_input_port(self) -> InputPort:
        return self._target

    def get_angular_velocity_output_port(self) -> OutputPort:
        return self._omega

    def _calc_angular_velocity(self, context: Context, output: BasicVector) -> None:
        q = _quaternion(self._orientation.Eval(context), "orientation")
        target = None
        if self._target.HasValue(context):
            target = _quaternion(self._target.Eval(context), "target_orientation")
        output.SetFromVector(self._model.angular_velocity(q, target=target, frame=self._frame))


def AddQuatDSSystem(
    builder: DiagramBuilder,
    model: QuatDS,
    frame: str = "world",
    name: str = "quatds",
    orientation_source: OutputPort | None = None,
    target_source: OutputPort | None = None,
) -> QuatDSSystem:
    """Add a :class:`QuatDSSystem` named ``name`` to ``builder``; connect the given sources.

    ``orientation_source`` / ``target_source`` are output ports of size 4
    (wxyz) already in ``builder``; either may be None and wired later.
    """
    system = builder.AddSystem(QuatDSSystem(model, frame=frame))
    system.set_name(name)
    if orientation_source is not None:
        builder.Connect(orientation_source, system.get_orientation_input_port())
    if target_source is not None:
        builder.Connect(target_source, system.get_target_orientation_input_port())
    return system
