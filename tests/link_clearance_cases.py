"""Shared set-ups of the link-clearance tests and the kernel cases (test_kernels.py registers them).

The references are independent of the kernels: the numpy distances of
``seds_drake.control.link_clearance`` and Drake's point positions and Jacobians
(``LinkClearanceSystem.reference_velocity``).
"""

from __future__ import annotations

from functools import cache

import numpy as np
from seds_drake.diagrams.arm import make_arm_plant
from seds_drake.diagrams.link_clearance import link_clearance_task
from seds_drake.systems.link_clearance import LinkClearanceSystem

from seds_drake.arm.dynamics import ChainDynamics
from seds_drake.control import link_clearance as lc
from seds_drake.ds.obstacles import parse_obstacles
from seds_drake.kernels.chain import joint_rotations

#: World-frame obstacles around the arm's workspace (the robot frame's origin is 1.1 m up).
OBSTACLES = [
    {"name": "ball", "shape": "sphere", "center": [0.30, -0.45, 1.225], "radius": 0.05},
    {"name": "board", "shape": "box", "center": [0.45, -0.2, 0.95], "size": [0.3, 0.2, 0.04],
     "rpy_deg": [10, 20, 30]},
    {"name": "post", "shape": "cylinder", "center": [0.2, -0.65, 0.9], "radius": 0.05,
     "length": 0.3, "rpy_deg": [40, 0, 10]},
]  # fmt: skip


#: Spheres only: their distance is smooth outside them, where a box's or a cylinder's is C^1
#: across its face, edge and corner regions (a time stencil there is only O(h) accurate).
SPHERES = [
    OBSTACLES[0],
    {"name": "ball2", "shape": "sphere", "center": [0.45, -0.2, 0.95], "radius": 0.08},
]


@cache
def setup(n_dof: int = 7, gain: float = 1.0, influence_m: float = 0.6, smooth: bool = False):
    """(arm, task, LinkClearanceSystem, chain params, dof) for ``n_dof`` joints."""
    arm, _ = make_arm_plant(n_dof)
    obstacles = parse_obstacles(SPHERES if smooth else OBSTACLES)
    task = link_clearance_task(arm, obstacles, gain, influence_m)
    system = LinkClearanceSystem(arm.plant, task)
    params, dof, _ = ChainDynamics(arm.plant).packed()
    return arm, task, system, params, dof


def configurations(arm, count: int, seed: int):
    """Joint positions inside the limits."""
    plant = arm.plant
    rng = np.random.default_rng(seed)
    low, high = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    return [rng.uniform(low, high) for _ in range(count)]


def case_signed_distance(kernel, samples) -> None:
    rows = lc.obstacle_table(parse_obstacles(OBSTACLES))
    rng = np.random.default_rng(3)
    grad = np.empty(3)
    for row in rows:
        centre = row[lc.CENTRE : lc.CENTRE + 3]
        for p in centre + rng.normal(0.0, 0.12, (200, 3)):  # inside and outside
            d, g = lc.signed_distance(row, p)
            assert abs(kernel.compiled(row, p, grad) - d) <= 1e-14
            np.testing.assert_allclose(grad, g, rtol=0, atol=1e-14)


def case_clearance_velocity(kernel, samples) -> None:
    for n_dof in (5, 7):
        arm, task, system, params, dof = setup(n_dof)
        for q in configurations(arm, 5, seed=n_dof):
            out = np.zeros(n_dof)
            kernel.compiled(params, dof, joint_rotations(params, dof, q), task.spheres,
                            task.obstacles, task.gain, task.influence_m, out)  # fmt: skip
            expected = system.reference_velocity(q)
            assert np.abs(expected).max() > 1e-3  # the obstacles act at these q
            np.testing.assert_allclose(out, expected, rtol=0, atol=1e-12 * np.abs(expected).max())


def case_clearance_derivatives(kernel, samples) -> None:
    # Against the Drake path differentiated along the same polynomial with half the step.
    arm, task, system, params, dof = setup(7, smooth=True)
    rng = np.random.default_rng(5)
    checked = 0
    for q in configurations(arm, 8, seed=11):
        rates = rng.normal(0.0, [[0.8], [3.0], [10.0]], (3, 7))
        out = np.zeros((4, 7))
        smallest = kernel.compiled(params, dof, q, rates, 4, task.spheres, task.obstacles,
                                   task.gain, task.influence_m, task.step_s, out)  # fmt: skip
        if smallest < 0.02:
            continue  # a penetrating sphere: u is only C^1 at d = 0
        h = 0.5 * task.step_s

        def path(tau, q=q, rates=rates):
            qt = q + tau * rates[0] + tau**2 / 2 * rates[1] + tau**3 / 6 * rates[2]
            return system.reference_velocity(qt)

        f = np.array([path(j * h) for j in (-2, -1, 0, 1, 2)])
        first = (f[0] - 8 * f[1] + 8 * f[3] - f[4]) / (12 * h)
        second = (-f[0] + 16 * f[1] - 30 * f[2] + 16 * f[3] - f[4]) / (12 * h * h)
        scale = np.abs(f[2]).max()
        np.testing.assert_allclose(out[0], f[2], rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(out[1], first, rtol=0, atol=1e-7 * np.abs(first).max())
        np.testing.assert_allclose(out[2], second, rtol=0, atol=1e-6 * np.abs(second).max())
        checked += 1
    assert checked >= 3
