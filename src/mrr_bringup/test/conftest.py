"""A small recorded run of the real arm description, for the view, bag-frame and video tests."""

from __future__ import annotations

import math
from pathlib import Path

import mrr_description
import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped, WrenchStamped
from mrr_bringup.recorder import BagWriter
from mrr_bringup.rosbag2_schema import QosProfile
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from mrr_msgs.msg import DoorState, ModuleState

T0 = 1_800_000_000_000_000_000
RATE = 50.0
DURATION = 3.0
STAGES = ((0.0, "approach"), (0.8, "grasp"), (1.2, "pull"), (2.4, "reposition"))


def _joint_path(names, t: float) -> list[float]:
    return [0.2 * math.sin(0.7 * t + k) for k in range(len(names))]


@pytest.fixture
def arm_bag(tmp_path: Path) -> Path:
    """A fresh :func:`write_arm_bag` under the test's own directory."""
    return write_arm_bag(tmp_path)


@pytest.fixture(scope="module")
def shared_arm_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One :func:`write_arm_bag` for a whole test module (tests that only read it)."""
    return write_arm_bag(tmp_path_factory.mktemp("arm_bag"))


def write_arm_bag(tmp_path: Path) -> Path:
    """A 3 s bag: description, 50 Hz joint states of every arm joint, cart, door, stages.

    The cart turns 0.1 rad about z and moves 0.1 m along x over the run; the door opens to
    10 deg. Returns the bag directory (``<tmp>/demo/force``).
    """
    arm = mrr_description.get_assembly("thesis_arm")
    names = list(arm.joint_names)
    bag = tmp_path / "demo" / "force"
    latched = QosProfile(reliability="reliable", durability="transient_local")
    with BagWriter(bag) as w:
        w.add_topic("/robot_description", "std_msgs/msg/String", [latched])
        w.add_topic("/joint_states", "sensor_msgs/msg/JointState", [QosProfile()])
        w.add_topic("/sim/cart_pose", "geometry_msgs/msg/PoseStamped", [QosProfile()])
        w.add_topic("/sim/door", "mrr_msgs/msg/DoorState", [QosProfile()])
        w.add_topic("/mrr/supervisor/stage", "std_msgs/msg/String", [latched])
        w.add_topic(
            "/mrr/supervisor/wrench_command", "geometry_msgs/msg/WrenchStamped", [QosProfile()]
        )
        for module in ("waist", "shoulder", "elbow"):
            w.add_topic(f"/mrr/{module}/state", "mrr_msgs/msg/ModuleState", [QosProfile()])
        w.write("/robot_description", serialize_message(String(data=arm.urdf())), T0)
        stages = list(STAGES)
        for i in range(int(DURATION * RATE) + 1):
            t = i / RATE
            stamp = T0 + int(t * 1e9) + 1000
            while stages and stages[0][0] <= t:
                w.write(
                    "/mrr/supervisor/stage", serialize_message(String(data=stages[0][1])), stamp
                )
                stages.pop(0)
            q = _joint_path(names, t)
            w.write("/joint_states", serialize_message(JointState(name=names, position=q)), stamp)
            cart = PoseStamped()
            cart.header.frame_id = "world"
            cart.pose.position.x = 1.2 + 0.1 * t / DURATION
            cart.pose.position.y = 0.5
            yaw = 0.1 * t / DURATION
            cart.pose.orientation.z, cart.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
            w.write("/sim/cart_pose", serialize_message(cart), stamp + 10)
            door = DoorState(angle=math.radians(10.0) * t / DURATION)
            door.knob_wrench.force.y = -20.0
            door.knob_wrench.force.x = 1.0
            w.write("/sim/door", serialize_message(door), stamp + 20)
            command = WrenchStamped()
            command.header.frame_id = "tool"
            command.wrench.force.y = -22.0
            w.write("/mrr/supervisor/wrench_command", serialize_message(command), stamp + 30)
            for k, module in enumerate(("waist", "shoulder", "elbow")):
                mode = ModuleState.MODE_POSITION if t < 1.2 else ModuleState.MODE_PASSIVE
                state = ModuleState(module=module, mode=mode, position=q[k], torque=float(k) + t)
                w.write(f"/mrr/{module}/state", serialize_message(state), stamp + 40)
    return bag


@pytest.fixture
def arm_positions():
    """The joint positions of :func:`arm_bag` at a time, by name."""
    names = list(mrr_description.get_assembly("thesis_arm").joint_names)
    return lambda t: dict(zip(names, _joint_path(names, t), strict=True))


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(24)
