"""NullSpacePD: null-space motion towards a nominal configuration and its derivatives, (5.6)-(5.9).

::

                         ┌─────────────┐
          link_state ───►│             ├──► null_velocity      (n, rad/s)
   link_acceleration ───►│ NullSpacePD ├──► null_acceleration  (n, rad/s^2)
           link_jerk ───►│             ├──► null_jerk          (n, rad/s^3)
                         │             ├──► null_snap          (n, rad/s^4)
                         └─────────────┘

- ``link_state`` (2n): measured ``[q; q']``; ``link_acceleration``,
  ``link_jerk`` (n each): ``q''``, ``q'''``.
- ``null_velocity = K (q_nominal - q) - D q'`` (5.6a), ``null_acceleration
  = -K q' - D q''`` (5.6b), ``null_jerk = -K q'' - D q'''`` (5.6c),
  ``null_snap = -K q'''`` (ours).  For the snap the link snap ``q''''`` is
  taken as zero: nothing in the loop measures or estimates it, and a
  numerical derivative of the estimated jerk would inject noise at the
  highest order for a term the weak damping D makes small.
- ``max_speed`` c (optional) saturates the pull ``p = K (q_nominal - q)`` per
  joint, ``c p / sqrt(c^2 + p^2)``, and the outputs are its exact derivatives
  (the same kernel as the fast tick's, ``seds_drake.kernels.reaching``).

The gains default to the thesis's (5.7)-(5.9) for the 5-DoF arm and to their
7-DoF generalisation (``seds_drake.core.constants``); the outputs feed the
``null_*`` inputs of :class:`JacobianReferenceMapper`.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import (
    Context,
    DiagramBuilder,
    InputPort,
    LeafSystem,
    OutputPort,
    System,
)

from seds_drake.core import constants
from seds_drake.core.constants import ORDER_NAMES
from seds_drake.core.validation import as_int, as_per_joint, as_vector, require_finite
from seds_drake.ds.speed_limit import check_limit
from seds_drake.kernels.reaching import null_space_references

__all__ = ["NullSpacePD", "AddNullSpacePD", "default_null_space_gains"]


def default_null_space_gains(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The project's null-space gains for an n-joint arm (thesis (5.7)-(5.9) for n = 5).

    Returns
    -------
    stiffness, damping, q_nominal : arrays of shape (n,)
    """
    if n == 5:
        return (
            constants.NULL_SPACE_STIFFNESS_5DOF.copy(),
            constants.NULL_SPACE_DAMPING_5DOF.copy(),
            constants.NULL_SPACE_NOMINAL_5DOF_RAD.copy(),
        )
    if n == 7:
        return (
            constants.NULL_SPACE_STIFFNESS_7DOF.copy(),
            constants.NULL_SPACE_DAMPING_7DOF.copy(),
            constants.NULL_SPACE_NOMINAL_7DOF_RAD.copy(),
        )
    raise ValueError(f"no default null-space gains for {n} joints (only 5 and 7); pass them")


class NullSpacePD(LeafSystem):
    """PD pull towards ``q_nominal`` for the null space of the task, (5.6).

    Parameters
    ----------
    stiffness : ndarray, optional
        Diagonal of K_null, 1/s, > 0 (shape (n,), or one value for all).
    damping : ndarray, optional
        Diagonal of D_null, dimensionless, >= 0 (shape (n,), or one value).
    q_nominal : ndarray, optional
        Resting configuration, rad (shape (n,)).
    n_dof : int, optional
        Number of joints when all three are left None: 5 or 7 take
        the defaults of ``seds_drake.core.constants``; a missing one of the
        three is also taken from there (by n).
    max_speed : float, optional
        Saturate the pull ``p = K (q_nominal - q)`` per joint at this speed c,
        rad/s: ``c phi(p / c)``, ``phi(u) = u / sqrt(1 + u^2)``, with the
        outputs its exact time derivatives
        (:func:`seds_drake.kernels.reaching.null_space_references`, as the fast
        tick computes them); None: the linear PD (5.6).

    Ports: see the module docstring.
    """

    def __init__(
        self,
        stiffness: np.ndarray | None = None,
        damping: np.ndarray | None = None,
        q_nominal: np.ndarray | None = None,
        n_dof: int | None = None,
        max_speed: float | None = None,
    ) -> None:
        super().__init__()
        self._max_speed = check_limit(max_speed, "max_speed")
        given = [np.asarray(g).size for g in (stiffness, damping, q_nominal) if g is not None]
        if n_dof is None:
            if not given:
                raise ValueError("NullSpacePD needs n_dof or the gains")
            n_dof = given[0]
        n = as_int(n_dof, "n_dof", minimum=1)
        if len(given) < 3:
            K0, D0, q0 = default_null_space_gains(n)
            stiffness = K0 if stiffness is None else stiffness
            damping = D0 if damping is None else damping
            q_nominal = q0 if q_nominal is None else q_nominal
        self._K = as_per_joint(stiffness, n, "stiffness", positive=True)
        self._D = as_per_joint(damping, n, "damping", nonnegative=True)
        self._q_nominal = as_vector(q_nominal, n, "q_nominal").copy()
        self._n = n

        self._state = self.DeclareVectorInputPort("link_state", 2 * n)
        self._acc = self.DeclareVectorInputPort("link_acceleration", n)
        self._jerk = self.DeclareVectorInputPort("link_jerk", n)
        zeros = np.zeros(n)
        state, acc, jerk = self._state, self._acc, self._jerk

        def calc(order: int, reads_acc: bool, reads_jerk: bool):
            # Output `order` (0: velocity ... 3: snap) from the inputs it reads (others zero).
            def output(context: Context, out) -> None:
                x = self._finite(state, context)
                q_ddot = self._finite(acc, context) if reads_acc else zeros
                q_dddot = self._finite(jerk, context) if reads_jerk else zeros
                values = np.empty((order + 1, n))
                null_space_references(x[:n], x[n:], q_ddot, q_dddot, self._K, self._D,
                                      self._q_nominal, self._max_speed, order + 1, values)
                out.SetFromVector(values[order])

            return output

        # Each order reads the state (the saturated pull's derivatives hold q and q') and
        # the link derivatives up to its own: (5.6a)-(5.6c), the snap with q^(4) = 0.
        wiring = (("null_velocity", False, False), ("null_acceleration", True, False),
                  ("null_jerk", True, True), ("null_snap", True, True))
        self._outputs = []
        for order, (name, reads_acc, reads_jerk) in enumerate(wiring):
            tickets = {state.ticket()}
            tickets |= {acc.ticket()} if reads_acc else set()
            tickets |= {jerk.ticket()} if reads_jerk else set()
            self._outputs.append(self.DeclareVectorOutputPort(
                name, n, calc(order, reads_acc, reads_jerk), tickets))

    def _finite(self, port: InputPort, context: Context) -> np.ndarray:
        # Every output's Calc: the input's value, checked without a copy.
        return require_finite(port.Eval(context), f"NullSpacePD: input {port.get_name()!r}")

    @property
    def stiffness(self) -> np.ndarray:
        """Diagonal of K_null, shape (n,)."""
        return self._K.copy()

    @property
    def damping(self) -> np.ndarray:
        """Diagonal of D_null, shape (n,)."""
        return self._D.copy()

    @property
    def q_nominal(self) -> np.ndarray:
        """Nominal configuration, rad, shape (n,)."""
        return self._q_nominal.copy()

    def get_link_state_input_port(self) -> InputPort:
        return self._state

    def get_link_acceleration_input_port(self) -> InputPort:
        return self._acc

    def get_link_jerk_input_port(self) -> InputPort:
        return self._jerk

    def get_null_velocity_output_port(self) -> OutputPort:
        return self._outputs[0]

    def get_null_acceleration_output_port(self) -> OutputPort:
        return self._outputs[1]

    def get_null_jerk_output_port(self) -> OutputPort:
        return self._outputs[2]

    def get_null_snap_output_port(self) -> OutputPort:
        return self._outputs[3]


def AddNullSpacePD(
    builder: DiagramBuilder,
    arm_plant,
    stiffness: np.ndarray | None = None,
    damping: np.ndarray | None = None,
    q_nominal: np.ndarray | None = None,
    link_derivatives: System | None = None,
    mapper: System | None = None,
    name: str = "null_space_pd",
    max_speed: float | None = None,
) -> NullSpacePD:
    """Add a :class:`NullSpacePD` for an arm and connect what is given.

    Parameters
    ----------
    builder : DiagramBuilder
        The diagram builder holding ``arm_plant.plant``.
    arm_plant
        An ``ArmPlant``; its plant's state output feeds ``link_state``
        and its number of velocities sets n (and the default gains).
    stiffness, damping, q_nominal
        As in :class:`NullSpacePD`.
    link_derivatives : System, optional
        System with outputs ``link_acceleration``
        and ``link_jerk``.
    mapper : System, optional
        System with inputs ``null_*``
        (JacobianReferenceMapper), fed from the outputs.
    name : str
        The system's name in the diagram.
    max_speed : float, optional
        As in :class:`NullSpacePD`.

    Returns
    -------
    NullSpacePD
        The added system.
    """
    plant = arm_plant.plant
    pd = builder.AddSystem(NullSpacePD(stiffness, damping, q_nominal, n_dof=plant.num_velocities(),
                                       max_speed=max_speed))
    pd.set_name(name)
    builder.Connect(plant.get_state_output_port(), pd.get_link_state_input_port())
    if link_derivatives is not None:
        for port in ("link_acceleration", "link_jerk"):
            if link_derivatives.HasOutputPort(port):
                builder.Connect(link_derivatives.GetOutputPort(port), pd.GetInputPort(port))
    if mapper is not None:
        for order in ORDER_NAMES:
            port = f"null_{order}"
            if mapper.HasInputPort(port):
                builder.Connect(pd.GetOutputPort(port), mapper.GetInputPort(port))
    return pd
