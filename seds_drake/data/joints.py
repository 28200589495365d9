"""Demonstrations from robot joint logs (``--data joints:PATH``), by forward kinematics.

Kinesthetic teaching records joint angles; SEDS learns the hand's (TCP's)
positions.  :class:`ForwardKinematics` loads a URDF into a Drake
``MultibodyPlant`` and evaluates a frame's pose in the plant's world frame at
each logged configuration.

The default robot is the project's arm (``models/urdf/arm7.urdf``, frame
``tcp``): a log has its 7 joint angles, or 5 (the thesis's arm, joints 6 and
7 held at zero).  ``--urdf FILE --frame NAME`` (``urdf=``, ``frame=``) selects
another robot; its root link is welded to the world when the URDF leaves it
free, and it may have only one-degree-of-freedom joints (revolute, prismatic).

A joint log is a CSV file (or a folder of them) with a header
``t,q1,...,qn``: time in seconds, then the plant's positions in its order
(radians for revolute joints, metres for prismatic ones; the order is that
of :meth:`ForwardKinematics.joint_names`); an optional ``demo`` column holds a
demonstration id, as in :mod:`seds_drake.data.csv_files`::

    t,q1,q2,q3,q4,q5,q6,q7
    0.000,0.10,-0.52,0.00,1.21,0.00,0.00,0.00
    0.010,0.11,-0.52,0.01,1.20,0.00,0.00,0.00
    ...

The TCP positions are in metres in the URDF's world frame (for the
project's arm: the torso's base frame, x forward, z up), the orientations
unit quaternions (w, x, y, z), sign-continuous along each demonstration.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from seds_drake.core import quaternion as Q
from seds_drake.data.demonstration import Demonstration
from seds_drake.data.tables import csv_files, read_table, split_demos

DEFAULT_URDF = "arm7.urdf"
"""The project's arm, in :mod:`seds_drake.models` (``models/urdf``)."""

DEFAULT_FRAME = "tcp"
"""The project's arm's tool-centre-point frame."""

DEFAULT_LOCKED = 2
"""The project's arm also takes logs of its first 5 joints: the last 2 are held at zero."""

_JOINT_COLUMN = re.compile(r"^q([1-9][0-9]*)$")


class ForwardKinematics:
    """World pose of one frame of a URDF robot as a function of its joint positions.

    Parameters
    ----------
    urdf : path or None
        The robot's URDF file; None for the project's arm.
    frame : str or None
        The frame whose pose is computed (a link name, or a frame the URDF
        defines); None for the project's arm's ``tcp``.  Required with ``urdf``.

    Attributes
    ----------
    n_positions : int
        Number of joint positions of the plant.
    joint_names : tuple of str
        The name of each position, in the plant's order (the order of the
        ``q1..qn`` columns).
    """

    def __init__(self, urdf: str | os.PathLike | None = None, frame: str | None = None) -> None:
        from pydrake.multibody.parsing import Parser
        from pydrake.multibody.plant import MultibodyPlant

        if urdf is None:
            from seds_drake.models import urdf_path

            path, frame_name = urdf_path(DEFAULT_URDF), frame or DEFAULT_FRAME
            self._lockable = DEFAULT_LOCKED
        else:
            path = Path(urdf)
            if not path.is_file():
                raise FileNotFoundError(f"--urdf: no URDF file at {path}")
            if not frame:
                raise ValueError(f"--urdf {path} needs --frame NAME: the frame whose pose "
                                 "the demonstrations follow (e.g. the tool or hand link)")
            frame_name = frame
            self._lockable = 0
        plant = MultibodyPlant(0.0)
        try:
            (instance,) = Parser(plant).AddModels(str(path))
        except (RuntimeError, ValueError) as err:
            first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
            raise ValueError(f"--urdf {path}: Drake cannot parse it ({first})") from None
        _weld_free_root(plant, instance)
        plant.Finalize()
        if not plant.HasFrameNamed(frame_name):
            frames = sorted({plant.get_frame(i).name() for i in plant.GetFrameIndices(instance)})
            raise ValueError(f"--frame {frame_name!r}: {path.name} has no such frame; "
                             f"its frames: {', '.join(frames)}")
        for index in plant.GetJointIndices(instance):
            joint = plant.get_joint(index)
            if joint.num_positions() > 1:
                raise ValueError(f"--urdf {path}: joint {joint.name()!r} ({joint.type_name()}) "
                                 "has several positions; only 1-DoF joints are supported")
        self.path = path
        self.frame_name = frame_name
        self._plant = plant
        self._frame = plant.GetFrameByName(frame_name)
        self._context = plant.CreateDefaultContext()
        self.n_positions = plant.num_positions()
        self.joint_names = tuple(
            plant.GetPositionNames(add_model_instance_prefix=False, always_add_suffix=False)
        )

    def accepts(self, n: int) -> bool:
        """Whether a log of ``n`` joint positions fits this robot."""
        return n == self.n_positions or (self._lockable and n == self.n_positions - self._lockable)

    def _full(self, q: np.ndarray) -> np.ndarray:
        if q.shape[1] == self.n_positions:
            return q
        return np.hstack([q, np.zeros((len(q), self.n_positions - q.shape[1]))])

    def __call__(self, q) -> tuple[np.ndarray, np.ndarray]:
        """Frame positions (T, 3) and orientations (T, 4, w first) at joint positions q (T, n).

        Orientations are made sign-continuous along the rows.
        """
        q = np.atleast_2d(np.asarray(q, dtype=float))
        if not self.accepts(q.shape[1]):
            raise ValueError(f"{self.path.name} has {self.n_positions} joint positions "
                             f"({', '.join(self.joint_names)}); got {q.shape[1]} per sample")
        q = self._full(q)
        x = np.empty((len(q), 3))
        quat = np.empty((len(q), 4))
        for i, qi in enumerate(q):
            self._plant.SetPositions(self._context, qi)
            pose = self._frame.CalcPoseInWorld(self._context)
            x[i] = pose.translation()
            quat[i] = pose.rotation().ToQuaternion().wxyz()
        return x, Q.make_continuous(quat)


def _weld_free_root(plant, instance) -> None:
    """Weld the model's root body to the world when no joint holds it (else Drake floats it)."""
    children = {plant.get_joint(i).child_body().index() for i in plant.GetJointIndices(instance)}
    for index in plant.GetBodyIndices(instance):
        if index not in children:
            plant.WeldFrames(plant.world_frame(), plant.get_body(index).body_frame())
            return


def load_joint_log(path: str | os.PathLike, urdf: str | os.PathLike | None = None,
                   frame: str | None = None, *,
                   kinematics: ForwardKinematics | None = None) -> list[Demonstration]:
    """TCP demonstrations from a joint log CSV (or a folder of them); see the module docstring.

    Parameters
    ----------
    path : path of a CSV file ``t,q1,...,qn[,demo]`` or a folder of them.
    urdf, frame : the robot and its frame (None: the project's arm and ``tcp``).
    kinematics : ForwardKinematics, optional
        A robot already loaded (then ``urdf`` and ``frame`` are ignored).

    Returns
    -------
    list of Demonstration
        ``t`` (T,) s, ``x`` (T, 3) m and ``q`` (T, 4) of the frame in the world,
        ``x_dot`` from the time stamps.

    Raises
    ------
    ValueError
        In one line naming the file, the row and the column for a malformed
        file (:func:`seds_drake.data.tables.read_table`); for columns other
        than t, q1..qn, demo; for q1..qn with a gap; for a number of joints the
        robot does not have; for a bad URDF or frame.
    """
    fk = kinematics or ForwardKinematics(urdf, frame)
    demos = []
    for file in csv_files(path):
        table = read_table(file, _joint_column)
        numbers = sorted(int(_JOINT_COLUMN.match(c)[1]) for c in table.columns if c != "t")
        if "t" not in table.columns or not numbers:
            raise ValueError(f"{file}: a joint log's header is t,q1,...,qn (got "
                             f"{','.join(table.columns)})")
        if numbers != list(range(1, len(numbers) + 1)):
            gap = min(set(range(1, len(numbers) + 1)) - set(numbers))
            raise ValueError(f"{file}: the header has q{numbers[-1]} but no q{gap}")
        if not fk.accepts(len(numbers)):
            raise ValueError(
                f"{file}: {len(numbers)} joint columns, but {fk.path.name} has "
                f"{fk.n_positions} joint positions ({', '.join(fk.joint_names)})"
                + (f" (or the first {fk.n_positions - fk._lockable})" if fk._lockable else "")
            )
        cols = [table.columns.index(f"q{k}") for k in numbers]
        for label, idx in split_demos(table):
            x, quat = fk(table.values[idx][:, cols])
            demos.append(Demonstration(t=table.column("t")[idx], x=x, q=quat, name=label))
    return demos


def _joint_column(name: str) -> str | None:
    if name == "t" or _JOINT_COLUMN.match(name):
        return None
    return "unknown column; a joint log has t, q1, ..., qn and optionally demo"
