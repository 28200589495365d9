"""bag: data: ROS 1 and ROS 2 bags written with rosbags' own writers, read back."""

from __future__ import annotations

import sys

import numpy as np
import pytest

pytest.importorskip("rosbags")

from rosbags.typesys import Stores, get_typestore  # noqa: E402

from seds_drake.core.constants import NULL_SPACE_NOMINAL_7DOF_RAD  # noqa: E402
from seds_drake.data import ForwardKinematics, load_bag, load_training_data  # noqa: E402

POSE = "geometry_msgs/msg/PoseStamped"
JOINTS = "sensor_msgs/msg/JointState"


def _pose_messages(store, n=8):
    Pose = store.types[POSE]
    Header = store.types["std_msgs/msg/Header"]
    Time = store.types["builtin_interfaces/msg/Time"]
    Point = store.types["geometry_msgs/msg/Point"]
    Quat = store.types["geometry_msgs/msg/Quaternion"]
    PoseT = store.types["geometry_msgs/msg/Pose"]
    t = 5.0 + np.cumsum(np.linspace(0.01, 0.02, n))
    x = np.column_stack([t, 2 * t, np.sin(t)])
    extra = {"seq": 0} if "seq" in Header.__dataclass_fields__ else {}  # ROS 1 headers
    msgs = []
    for ti, xi in zip(t, x, strict=True):
        sec = int(ti)
        stamp = Time(sec=sec, nanosec=int(round((ti - sec) * 1e9)))
        msgs.append((int(ti * 1e9), Pose(
            header=Header(stamp=stamp, frame_id="b", **extra),
            pose=PoseT(position=Point(x=xi[0], y=xi[1], z=xi[2]),
                       orientation=Quat(x=0.0, y=0.0, z=0.0, w=1.0)))))
    return t, x, msgs


def test_a_ros1_bag_of_poses(tmp_path):
    from rosbags.rosbag1 import Writer

    store = get_typestore(Stores.ROS1_NOETIC)
    t, x, msgs = _pose_messages(store)
    path = tmp_path / "demo.bag"
    with Writer(path) as writer:
        conn = writer.add_connection("/hand", POSE, typestore=store)
        for stamp, msg in msgs:
            writer.write(conn, stamp, store.serialize_ros1(msg, POSE))
    (demo,) = load_bag(path, "/hand")
    np.testing.assert_allclose(demo.t, t, atol=1e-6)
    np.testing.assert_allclose(demo.x, x, atol=1e-15)
    np.testing.assert_allclose(demo.q, np.tile([1.0, 0, 0, 0], (len(t), 1)))


def _ros2_bag(path, topic, msgtype, msgs, store):
    from rosbags.rosbag2 import Writer

    with Writer(path, version=9) as writer:
        conn = writer.add_connection(topic, msgtype, typestore=store)
        for stamp, msg in msgs:
            writer.write(conn, stamp, store.serialize_cdr(msg, msgtype))
    return path


def _joint_messages(store, names, q, t):
    State = store.types[JOINTS]
    Header = store.types["std_msgs/msg/Header"]
    Time = store.types["builtin_interfaces/msg/Time"]
    msgs = []
    for ti, qi in zip(t, q, strict=True):
        sec = int(ti)
        msgs.append((int(ti * 1e9), State(
            header=Header(stamp=Time(sec=sec, nanosec=int(round((ti - sec) * 1e9))), frame_id=""),
            name=list(names), position=np.ascontiguousarray(qi, dtype=float), velocity=np.zeros(0),
            effort=np.zeros(0))))
    return msgs


def test_a_ros2_bag_of_joint_states_goes_through_forward_kinematics(tmp_path):
    store = get_typestore(Stores.ROS2_HUMBLE)
    t = np.linspace(1.0, 1.5, 12)
    q = NULL_SPACE_NOMINAL_7DOF_RAD + 0.3 * np.sin(t[:, None] + np.arange(7))
    # Names in another order than the plant's, and one joint the robot does not have.
    names = ["gripper", *(f"joint{i}" for i in (3, 1, 2, 4, 5, 7, 6))]
    order = [3, 1, 2, 4, 5, 7, 6]
    values = np.column_stack([np.zeros(len(t)), q[:, [k - 1 for k in order]]])
    bag = _ros2_bag(tmp_path / "js", "/joint_states", JOINTS,
                    _joint_messages(store, names, values, t), store)
    (demo,) = load_bag(bag, "/joint_states")
    x, quat = ForwardKinematics()(q)
    np.testing.assert_allclose(demo.x, x, atol=1e-12)
    np.testing.assert_allclose(demo.q, quat, atol=1e-12)
    with pytest.raises(ValueError, match="holds joint states; forward kinematics gives metres"):
        load_bag(bag, "/joint_states", units="mm")
    short = _ros2_bag(tmp_path / "short", "/joint_states", JOINTS,
                      _joint_messages(store, names[:4], values[:, :4], t), store)
    with pytest.raises(ValueError, match="message 0 has no position of joint 'joint4'"):
        load_bag(short, "/joint_states")


def test_bag_errors_name_the_bag_and_topic(tmp_path):
    store = get_typestore(Stores.ROS2_HUMBLE)
    _, _, msgs = _pose_messages(store)
    bag = _ros2_bag(tmp_path / "b", "/hand", POSE, msgs, store)
    with pytest.raises(ValueError, match=r"has no topic '/tcp'; its topics: /hand"):
        load_bag(bag, "/tcp")
    few = _ros2_bag(tmp_path / "few", "/hand", POSE, msgs[:3], store)
    with pytest.raises(ValueError, match="has 3 messages; at least 5"):
        load_bag(few, "/hand")
    with pytest.raises(ValueError, match="neither a bag"):
        load_bag(tmp_path / "b" / "metadata.yaml", "/hand")
    with pytest.raises(ValueError, match="bag:PATH:TOPIC"):
        load_training_data(f"bag:{bag}")
    folder = tmp_path / "many"
    folder.mkdir()
    for name in ("2", "1"):
        _ros2_bag(folder / name, "/hand", POSE, msgs, store)
    assert [d.name for d in load_bag(folder, "/hand")] == ["1 /hand", "2 /hand"]


def test_without_rosbags_the_error_names_the_extra(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "rosbags.highlevel", None)
    with pytest.raises(ImportError, match=r"pip install seds-drake\[ros\]"):
        load_bag(tmp_path, "/hand")
