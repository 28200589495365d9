"""LinkDerivativeEstimator: link acceleration q'' and jerk q''' from the elastic-joint model.

::

                  +-------------------------+
    link_state -->|                         |--> link_acceleration
    motor_state ->| LinkDerivativeEstimator |--> link_jerk
                  +-------------------------+

Ports (n joints): ``link_state`` (2n: q rad, q' rad/s), ``motor_state`` (2n:
theta rad, theta' rad/s); ``link_acceleration`` (n, rad/s^2) =
M^-1 (psi(theta - q) - C q' - g) and ``link_jerk`` (n, rad/s^3), its time
derivative, both from the model with tau_ext = 0 (the same functions the
EspController uses, :class:`seds_drake.control.esp.ElasticArmModel`).
"""

from __future__ import annotations

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import BasicVector, Context, LeafSystem

from seds_drake.arm.springs import JointSprings
from seds_drake.control.esp import DEFAULT_STEP_S, ElasticArmModel


class LinkDerivativeEstimator(LeafSystem):
    """Model-based q'' and q''' of the links.

    Parameters
    ----------
    plant : MultibodyPlant
        The finalized arm plant (its parameters, read once, or a private
        context of it: ``backend``).
    springs : JointSprings
        The joint springs, one per joint.
    step : float
        Finite-difference step along the motion for q''', seconds.
    backend : {"auto", "compiled", "plant"}
        How q'' and q''' are computed (:class:`~seds_drake.control.esp.ElasticArmModel`):
        by default one compiled kernel per evaluation where the plant is a
        serial chain of revolute joints, else pydrake calls on the plant.
    """

    def __init__(
        self,
        plant: MultibodyPlant,
        springs: JointSprings,
        step: float = DEFAULT_STEP_S,
        backend: str = "auto",
    ):
        super().__init__()
        self.model = ElasticArmModel(plant, springs, step, backend)
        n = self.model.n
        self.n = n
        self._x_port = self.DeclareVectorInputPort("link_state", 2 * n)
        self._m_port = self.DeclareVectorInputPort("motor_state", 2 * n)
        self._acc_port = self.DeclareVectorOutputPort(
            "link_acceleration", n, self._calc_acceleration
        )
        self._jerk_port = self.DeclareVectorOutputPort("link_jerk", n, self._calc_jerk)
        self._memo_key = None
        self._memo = None

    def get_link_state_input_port(self):
        return self._x_port

    def get_motor_state_input_port(self):
        return self._m_port

    def get_link_acceleration_output_port(self):
        return self._acc_port

    def get_link_jerk_output_port(self):
        return self._jerk_port

    def _evaluate(self, context: Context):
        x = self._x_port.Eval(context)
        m = self._m_port.Eval(context)
        key = np.r_[x, m]
        # Both outputs come from one evaluation; reuse it when the inputs repeat.
        if self._memo_key is None or not np.array_equal(key, self._memo_key):
            n = self.n
            self._memo = self.model.link_acceleration_and_jerk(x[:n], x[n:], m[:n], m[n:])
            self._memo_key = key
        return self._memo

    def _calc_acceleration(self, context: Context, output: BasicVector):
        output.SetFromVector(self._evaluate(context)[0])

    def _calc_jerk(self, context: Context, output: BasicVector):
        output.SetFromVector(self._evaluate(context)[1])
