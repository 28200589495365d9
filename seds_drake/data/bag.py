"""Demonstrations from ROS 1 and ROS 2 bags (``--data bag:PATH:TOPIC``), read with ``rosbags``.

``rosbags`` is pure Python and optional: ``pip install seds-drake[ros]``.

``PATH`` is one bag (a ROS 1 ``.bag`` file or a ROS 2 bag folder, the one
with ``metadata.yaml``), which is one demonstration, or a folder of bags, one
demonstration each, read in name order.  ``TOPIC`` carries either

- ``geometry_msgs/PoseStamped``: the hand's pose; positions in the data's
  units, orientations ``(w, x, y, z)`` from the message's ``(x, y, z, w)``;
- ``sensor_msgs/JointState``: joint positions, matched to the robot's joints
  by name and turned into the TCP's pose by forward kinematics
  (:class:`seds_drake.data.joints.ForwardKinematics`; metres).

Time stamps are the messages' ``header.stamp`` (seconds); when every stamp of
a bag is zero (an unstamped publisher), the time the bag recorded each
message is used instead.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from seds_drake.core import quaternion as Q
from seds_drake.data.demonstration import MIN_SAMPLES, Demonstration

POSE_TYPE = "geometry_msgs/msg/PoseStamped"
JOINT_TYPE = "sensor_msgs/msg/JointState"


def _rosbags():
    try:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise ImportError(
            "reading ROS bags needs the rosbags package: pip install seds-drake[ros]"
        ) from None
    return AnyReader, Stores, get_typestore


def _is_bag(path: Path) -> bool:
    return (path.is_file() and path.suffix == ".bag") or (path / "metadata.yaml").is_file()


def bag_paths(path: str | os.PathLike) -> list[Path]:
    """``[path]`` for one bag, the bags inside a folder of bags (sorted by name)."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no bag at {path}")
    if _is_bag(path):
        return [path]
    if path.is_dir():
        bags = sorted(p for p in path.iterdir() if _is_bag(p))
        if bags:
            return bags
    raise ValueError(f"{path} is neither a bag (a ROS 1 .bag file, a ROS 2 folder with "
                     "metadata.yaml) nor a folder of bags")


def load_bag(path: str | os.PathLike, topic: str, urdf: str | os.PathLike | None = None,
             frame: str | None = None, *, units: str | None = None) -> list[Demonstration]:
    """Demonstrations from the messages of ``topic`` in one bag or a folder of bags.

    Parameters
    ----------
    path : a ROS 1 ``.bag`` file, a ROS 2 bag folder, or a folder of either.
    topic : str
        A topic of type ``geometry_msgs/PoseStamped`` or ``sensor_msgs/JointState``.
    urdf, frame :
        The robot for JointState messages (None: the project's arm, ``tcp``).
    units : str or None
        The data's declared length unit: JointState topics give metres, so
        another unit is an error; None or "m" passes.

    Returns
    -------
    list of Demonstration, one per bag, named ``"<bag> <topic>"``.

    Raises
    ------
    ImportError
        Without ``rosbags``, naming ``pip install seds-drake[ros]``.
    ValueError
        Naming the bag: a topic it lacks (listing the topics it has), of
        another type, with fewer than 5 messages, with stamps that do not
        increase (with the message's index), or JointState messages that lack
        one of the robot's joints.
    """
    AnyReader, Stores, get_typestore = _rosbags()
    if not isinstance(topic, str) or not topic:
        raise ValueError("a bag spec is bag:PATH:TOPIC; the topic is missing")
    fk = None
    demos = []
    for bag in bag_paths(path):
        try:
            reader = AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_HUMBLE))
            reader.open()
        except Exception as err:  # rosbags raises its own error types for unreadable bags
            raise ValueError(f"{bag} is not a readable bag ({err})") from None
        try:
            connections = [c for c in reader.connections if c.topic == topic]
            if not connections:
                topics = sorted({c.topic for c in reader.connections})
                raise ValueError(f"{bag} has no topic {topic!r}; its topics: {', '.join(topics)}")
            types = {c.msgtype for c in connections}
            if types - {POSE_TYPE, JOINT_TYPE} or len(types) > 1:
                raise ValueError(f"{bag}: topic {topic} is {', '.join(sorted(types))}; "
                                 f"expected {POSE_TYPE} or {JOINT_TYPE}")
            msgtype = types.pop()
            stamps, record, rows, names = [], [], [], None
            for conn, timestamp, raw in reader.messages(connections=connections):
                msg = reader.deserialize(raw, conn.msgtype)
                stamps.append(msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec)
                record.append(1e-9 * timestamp)
                if msgtype == POSE_TYPE:
                    p, o = msg.pose.position, msg.pose.orientation
                    rows.append([p.x, p.y, p.z, o.w, o.x, o.y, o.z])
                else:
                    names = names or tuple(msg.name)
                    rows.append(dict(zip(msg.name, np.asarray(msg.position, float), strict=False)))
        finally:
            reader.close()
        label = f"{bag.name} {topic}"
        if len(rows) < MIN_SAMPLES:
            raise ValueError(f"{bag}: topic {topic} has {len(rows)} messages; at least "
                             f"{MIN_SAMPLES} are needed")
        t = np.array(stamps if any(stamps) else record)
        bad = np.flatnonzero(~(np.diff(t) > 0.0))
        if len(bad):
            j = int(bad[0]) + 1
            raise ValueError(f"{bag}: topic {topic}, message {j}: time {float(t[j])!r} s does not "
                             f"follow {float(t[j - 1])!r} s (stamps must increase)")
        if msgtype == POSE_TYPE:
            arr = np.array(rows, dtype=float)
            norm = np.linalg.norm(arr[:, 3:], axis=1)
            if not np.all(norm > 1e-6):
                j = int(np.flatnonzero(~(norm > 1e-6))[0])
                raise ValueError(f"{bag}: topic {topic}, message {j}: the orientation has "
                                 "norm zero")
            x, q = arr[:, :3], Q.make_continuous(arr[:, 3:] / norm[:, None])
        else:
            if units not in (None, "m"):
                raise ValueError(f"--units {units}: {bag} topic {topic} holds joint states; "
                                 "forward kinematics gives metres")
            if fk is None:
                from seds_drake.data.joints import ForwardKinematics

                fk = ForwardKinematics(urdf, frame)
            x, q = fk(_joint_matrix(bag, topic, rows, fk))
        demos.append(Demonstration(t=t, x=x, q=q, name=label))
    return demos


def _joint_matrix(bag: Path, topic: str, rows: list[dict], fk) -> np.ndarray:
    """JointState positions (T, n) in the robot's order, by joint name."""
    wanted = list(fk.joint_names)
    present = set(rows[0])
    if not set(wanted) <= present and fk.accepts(len(wanted) - 2):
        wanted = wanted[: len(wanted) - 2]  # the project's arm: the last two held at zero
    for j, row in enumerate(rows):
        missing = [n for n in wanted if n not in row]
        if missing:
            raise ValueError(f"{bag}: topic {topic}, message {j} has no position of joint "
                             f"{missing[0]!r} (it names {', '.join(row)})")
    q = np.array([[row[n] for n in wanted] for row in rows], dtype=float)
    if not np.all(np.isfinite(q)):
        j, k = np.argwhere(~np.isfinite(q))[0]
        raise ValueError(f"{bag}: topic {topic}, message {j}: joint {wanted[k]!r} is not finite")
    return q
