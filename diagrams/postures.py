"""Null-space posture targets: the arm's posture at a target in the branch it starts in.

The null-space PD (5.6) pulls the joints towards a nominal posture q_nominal.
With the thesis's fixed posture (5.9) the pull does not vanish at a target
whose inverse kinematics, in the branch the arm reaches it in, is far from
that posture: the weighted projector near a joint limit lets part of it into
the task, and the arm can stall short of the target
(docs/design/joint-limits.md).  :func:`branch_posture` chooses instead the
inverse-kinematics solution at the target nearest the start configuration,
inside the joint limits shrunk by :data:`BRANCH_POSTURE_MARGIN_RAD`: at the
target the pull is then zero.  The posture of such a branch can lie within
a few mrad of a limit (the branch meets the target only there).
"""

from __future__ import annotations

import numpy as np
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.solvers import Solve
from seds_drake.diagrams.workspace import tcp_position

__all__ = ["BRANCH_POSTURE_MARGIN_RAD", "branch_posture", "shrunk_joint_limits"]

#: How far inside each joint limit the branch posture is kept, rad: 1 mrad, 0.5 % of the band
#: (``constants.JOINT_LIMIT_BUFFER_RAD``, 0.2 rad) over which the mapper's joint-limit weights
#: fall.  A margin of the band's size would keep every weight at 1 at the posture, but the
#: branch the stalling random starts lie in reaches their target only within 2.3 mrad of joint
#: 1's lower limit (with joint 2 on its upper one): there is no posture at the target in that
#: branch farther inside, and a posture off the target keeps the pull alive at the target.  The
#: margin keeps the posture strictly inside the limits (off the stops, which act beyond them)
#: whatever the solver's constraint tolerance.
BRANCH_POSTURE_MARGIN_RAD = 1e-3


def shrunk_joint_limits(arm, margin: float) -> tuple[np.ndarray, np.ndarray]:
    """The joint limits of ``arm`` moved ``margin`` rad inwards, (lower, upper), each (n,).

    Raises ValueError when ``margin`` is negative or leaves a joint no range.
    """
    if not (np.isfinite(margin) and margin >= 0):
        raise ValueError(f"margin must be a number >= 0 (rad), got {margin!r}")
    plant = arm.plant
    lower = plant.GetPositionLowerLimits() + margin
    upper = plant.GetPositionUpperLimits() - margin
    if np.any(lower > upper):
        i = int(np.flatnonzero(lower > upper)[0])
        raise ValueError(f"margin {margin:g} rad leaves joint {i + 1} no range")
    return lower, upper


def branch_posture(
    arm,
    tcp_target,
    q_start,
    margin: float = BRANCH_POSTURE_MARGIN_RAD,
    tolerance: float = 1e-5,
) -> np.ndarray:
    """The joint angles (n,) at ``tcp_target`` nearest ``q_start``, ``margin`` inside the limits.

    A constrained inverse kinematics: minimise ``|q - q_start|^2`` subject to the
    TCP within ``tolerance`` m (per axis) of ``tcp_target`` (world, m) and
    ``lower + margin <= q <= upper - margin``, solved locally from ``q_start`` and
    from the nearest solution without limits pulled inside them (the nearer of
    the two is kept); the solution lies in the branch of the start configuration (the arm's current
    one), where the unconstrained solution nearest the default nominal posture
    may lie in another.  As a null-space posture target
    (``ReachingConfig.null_space_nominal``) the PD's pull then vanishes at the
    target.

    Parameters
    ----------
    arm : ArmPlant
    tcp_target : array (3,)
        World TCP position, m.
    q_start : array (n,)
        The start configuration, rad.
    margin : float
        rad (default :data:`BRANCH_POSTURE_MARGIN_RAD`).
    tolerance : float
        m.

    Returns
    -------
    ndarray (n,)

    Raises
    ------
    ValueError
        When no configuration within the shrunk limits reaches the target (one line).
    """
    plant = arm.plant
    n = plant.num_positions()
    target = np.asarray(tcp_target, dtype=float)
    if target.shape != (3,) or not np.all(np.isfinite(target)):
        raise ValueError(f"tcp_target must be a finite (3,) position, got {tcp_target!r}")
    q0 = np.asarray(q_start, dtype=float)
    if q0.shape != (n,) or not np.all(np.isfinite(q0)):
        raise ValueError(f"q_start must be {n} finite joint angles (rad), got {q_start!r}")
    lower, upper = shrunk_joint_limits(arm, margin)
    # Two starts of the local solver: q0 itself, and the branch's solution without limits
    # pulled inside them (from q0 alone the solver can slide into another branch when the
    # branch's solution lies beyond a limit).  The nearest solution found is kept.
    free, _ = _nearest_solution(arm, target, q0, q0, tolerance)
    best, reached = None, np.inf
    for guess in (q0, free):
        q_sol, error = _nearest_solution(arm, target, q0, np.clip(guess, lower, upper),
                                         tolerance, lower, upper)
        if error <= 2 * tolerance and (best is None or _distance(q_sol, q0) < _distance(best, q0)):
            best = q_sol
        reached = min(reached, error)
    if best is None:
        raise ValueError(
            f"no configuration reaches the TCP target {np.round(target, 4).tolist()} within the "
            f"joint limits shrunk by {margin:g} rad from the start {np.round(q0, 3).tolist()} "
            f"(closest found {1000 * reached:.1f} mm away)"
        )
    return np.clip(best, lower, upper)


def _distance(q, q0) -> float:
    return float(np.linalg.norm(q - q0))


def _nearest_solution(arm, target, q0, guess, tolerance, lower=None, upper=None):
    """One local solve: min |q - q0|^2 with the TCP at ``target`` (and q in [lower, upper]).

    Returns (q, TCP error in m); the error is infinite when the solver reports failure
    or the solution leaves the bounds.
    """
    plant = arm.plant
    ik = InverseKinematics(plant, with_joint_limits=False)
    ik.AddPositionConstraint(
        arm.tcp_frame, np.zeros(3), plant.world_frame(), target - tolerance, target + tolerance
    )
    q = ik.q()
    prog = ik.get_mutable_prog()
    if lower is not None:
        prog.AddBoundingBoxConstraint(lower, upper, q)
    prog.AddQuadraticErrorCost(np.eye(len(q0)), q0, q)
    prog.SetInitialGuess(q, guess)
    result = Solve(prog)
    q_sol = result.GetSolution(q)
    error = float(np.linalg.norm(tcp_position(arm, q_sol) - target))
    inside = lower is None or (np.all(q_sol >= lower - 1e-9) and np.all(q_sol <= upper + 1e-9))
    return q_sol, error if result.is_success() and inside else np.inf
