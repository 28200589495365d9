"""The logged signals of one random-start run, written for a look tick by tick.

``random-starts --signals DIR`` (:func:`~seds_drake.diagrams.studies.random_start_study`'s
``signals_dir``) calls :func:`save_run_signals` for every run it simulates.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from seds_drake.arm.kinematics import TcpKinematics
from seds_drake.core.files import atomic_output

__all__ = ["save_run_signals"]


def save_run_signals(folder: str | os.PathLike, index: int, reaching, run) -> Path:
    """Write one random-start run's logged signals to ``folder/run_<index>.npz``.

    The archive (no pickle) holds ``t`` and every logged signal under its own name
    (``link_state``, ``motor_velocity_reference``, ``joint_jerk_reference``, ...),
    the arm's ``lower_limits_rad`` and ``upper_limits_rad``, and
    ``task_sigma_min``: the smallest singular value of the TCP's translational
    Jacobian at each logged link configuration, which falls towards 0 where the
    arm nears a singularity of its position task (docs/design/joint-limits.md).
    """
    arm = reaching.arm
    n = arm.n_dof
    kinematics = TcpKinematics(arm.plant, arm.tcp_frame)
    q = np.asarray(run["link_state"])[:, :n]
    sigma = np.array([np.linalg.svd(kinematics.jacobian(qi)[3:], compute_uv=False)[-1]
                      for qi in q])
    arrays = {"t": np.asarray(run.t), **{k: np.asarray(run[k]) for k in run.signals},
              "lower_limits_rad": arm.plant.GetPositionLowerLimits(),
              "upper_limits_rad": arm.plant.GetPositionUpperLimits(),
              "task_sigma_min": sigma}
    path = Path(folder) / f"run_{int(index)}.npz"
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_output(path) as fh:
        np.savez(fh, **arrays)
    return path
