"""joint_driver_container: argument filtering, frame dispatch, and the container against module_sim.

The graph test starts ``module_sim`` (three modules), one container hosting two of them and a
standalone ``joint_driver`` for the third, all as real executables over python-can udp_multicast
with hop_limit 0; the hosted nodes must offer exactly what the standalone node offers.
"""

from __future__ import annotations

import os
import random
import time

import pytest
from mrr_joint_driver.bus_link import Received
from mrr_joint_driver.driver_container import hosted_node_args, split_frames
from mrr_joint_driver.driver_core import BusMeter
from mrr_protocol.bus_timing import frame_bits
from mrr_protocol.codec import Frame
from mrr_ros_common.module_watch import ModuleWatch
from rcl_interfaces.srv import ListParameters
from std_srvs.srv import SetBool

from mrr_msgs.msg import ModuleState
from mrr_msgs.srv import SetMode
from mrr_protocol import codec


def _frame(arbitration_id: int, data: bytes = b"", **flags: bool) -> Received:
    return Received(
        arbitration_id,
        data,
        0.0,
        flags.get("is_extended_id", False),
        flags.get("is_error_frame", False),
    )


def test_hosted_node_args_drop_only_the_container_naming_rules():
    argv = [
        "/x/joint_driver_container",
        "--ros-args",
        "-r",
        "__node:=joint_drivers",
        "--remap",
        "__ns:=/mrr",
        "-r",
        "joint_drivers:__name:=other",
        "-r",
        "/diagnostics:=/diag",
        "--params-file",
        "/p/joint_drivers.yaml",
        "-p",
        "use_sim_time:=true",
        "--",
        "positional",
        "--ros-args",
        "--log-level",
        "debug",
    ]
    assert hosted_node_args(argv) == [
        "--ros-args",
        "-r",
        "/diagnostics:=/diag",
        "--params-file",
        "/p/joint_drivers.yaml",
        "-p",
        "use_sim_time:=true",
        "--log-level",
        "debug",
    ]
    assert hosted_node_args(["prog", "--ros-args", "-r", "__node:=x"]) == []
    assert hosted_node_args(["prog", "plain"]) == []


def test_split_frames_sorts_each_frame_once():
    rng = random.Random(7)
    hosted = [1, 3]
    frames = []
    expected_own = {1: 0, 3: 0}
    expected_foreign = 0
    for _ in range(300):
        node_id = rng.choice([1, 2, 3, 6])
        frame = rng.choice([Frame.STATE, Frame.COMMAND, Frame.MODULE_HEARTBEAT])
        frames.append(_frame(codec.arbitration_id(frame, node_id), bytes(8)))
        if node_id in hosted:
            expected_own[node_id] += 1
        else:
            expected_foreign += 1
    garbage = [
        _frame(0x000),  # function code of node id 0
        _frame(0x7F0 | 3),  # function code not in the DBC, node id of a hosted module
        _frame(0x123, is_extended_id=True),
        _frame(0x40, is_error_frame=True),
    ]
    frames[10:10] = garbage
    own, broadcast, foreign = split_frames(frames, hosted)
    assert {k: len(v) for k, v in own.items()} == expected_own
    assert len(foreign) == expected_foreign
    assert broadcast == garbage
    for node_id, mine in own.items():
        assert all(f.arbitration_id & codec.NODE_ID_MASK == node_id for f in mine)
    # order is kept within each owner
    assert own[1] == [f for f in frames if f in own[1]]


def test_bus_meter_counts_each_frame_once_over_its_window():
    meter = BusMeter(1_000_000.0)
    data = bytes(range(8))
    for i in range(100):
        meter.add(i * 0.01, 0x183, data)
    meter.add(0.5, 0x7FF + 1, data)  # not an 11-bit id: ignored
    bits = frame_bits(0x183, data)
    assert meter.load(0.99) == pytest.approx(100 * bits / 1e6)
    assert meter.load(1.495) == pytest.approx(50 * bits / 1e6)


# ---------------------------------------------------------------------------- graph test
GROUP = "239.74.163.2"
RATE = 50.0  # Hz: generous on this shared machine
HOSTED = ["elbow", "waist"]
STANDALONE = "gripper_roll"


def _port() -> int:
    return 20000 + (os.getpid() * 31 + random.randrange(30000)) % 30000


class Observer(ModuleWatch):
    def __init__(self, modules: list[str]) -> None:
        super().__init__(modules, name="container_observer", timeout=30.0)

    def interface(self, module: str) -> dict[str, set[tuple[str, str]]]:
        """Publishers, subscriptions and services of /mrr/<module>, names relative to it."""
        node = self.node

        def relative(pairs):
            return {
                (name.replace(f"/mrr/{module}/", "~/"), ",".join(types)) for name, types in pairs
            }

        return {
            "publishers": relative(node.get_publisher_names_and_types_by_node(module, "/mrr")),
            "subscriptions": relative(node.get_subscriber_names_and_types_by_node(module, "/mrr")),
            "services": relative(node.get_service_names_and_types_by_node(module, "/mrr")),
        }


@pytest.fixture
def observer():
    made = Observer([*HOSTED, STANDALONE])
    yield made
    made.close()


def _common_args(port: int) -> list[str]:
    # Loss detection is not what these tests are about: a start-up stall of a few tens of ms on
    # a loaded 2-core host must not latch MODULE_LOST.
    return [
        "-r", "__ns:=/mrr", "-p", f"can.port:={port}", "-p", f"control_rate:={RATE}",
        "-p", "module_timeout:=0.5",
    ]  # fmt: skip


@pytest.mark.graph
def test_container_hosts_modules_like_standalone_drivers(process_group, observer):
    port = _port()
    process_group.start(
        "mrr_sim",
        "module_sim",
        *["--port", str(port), "--nice", "-10"],
        *["--module", "elbow:3", "--module", "waist:1", "--module", "gripper_roll:6"],
        name="module_sim",
    )
    container = process_group.start(
        "mrr_joint_driver",
        "joint_driver_container",
        "--ros-args",
        "-r",
        "__node:=joint_drivers",
        *_common_args(port),
        "-p",
        f"modules:=[{', '.join(HOSTED)}]",
        name="container",
    )
    standalone = process_group.start(
        "mrr_joint_driver",
        "joint_driver",
        "--ros-args",
        "-r",
        f"__node:={STANDALONE}",
        *_common_args(port),
        name="standalone",
    )
    for proc in (container, standalone):
        os.setpriority(os.PRIO_PROCESS, proc.popen.pid, -5)
    for module in [*HOSTED, STANDALONE]:
        observer.wait_for(module, lambda s: not s.status & ModuleState.STATUS_MODULE_LOST)

    # the same topics, services and parameters as the standalone driver, per module
    deadline = time.monotonic() + 20.0
    expected = {("/mrr", m) for m in [*HOSTED, STANDALONE]}
    while time.monotonic() < deadline:
        names = {(ns, name) for name, ns in observer.node.get_node_names_and_namespaces()}
        if expected <= names:
            break
        time.sleep(0.2)
    assert expected <= names, names
    time.sleep(1.0)  # endpoint discovery may lag the node's
    reference = observer.interface(STANDALONE)
    assert ("~/state", "mrr_msgs/msg/ModuleState") in reference["publishers"]
    assert ("~/set_mode", "mrr_msgs/srv/SetMode") in reference["services"]

    def parameters(module: str) -> list[str]:
        response = observer.call(
            ListParameters, f"/mrr/{module}/list_parameters", ListParameters.Request()
        )
        return sorted(response.result.names)

    for module in HOSTED:
        deadline = time.monotonic() + 10.0
        while observer.interface(module) != reference and time.monotonic() < deadline:
            time.sleep(0.2)  # discovery of the last endpoints may lag
        assert observer.interface(module) == reference, module
        assert parameters(module) == parameters(STANDALONE)
        state = observer.states[module][-1]
        assert state.module == module and state.mode == ModuleState.MODE_OFF

    # the asynchronous request services (answered by the module, completed by the control
    # thread) work for hosted nodes
    response = observer.call(SetBool, "/mrr/waist/set_brake", SetBool.Request(data=True))
    assert response.success, response.message

    # each hosted module is driven independently through its own services
    for module in HOSTED:
        response = observer.call(
            SetMode, f"/mrr/{module}/set_mode", SetMode.Request(mode=ModuleState.MODE_POSITION)
        )
        assert response.success, response.message
    observer.wait_for(
        "elbow",
        lambda s: (
            s.mode == ModuleState.MODE_POSITION and s.firmware_mode == ModuleState.MODE_POSITION
        ),
    )
    assert observer.states[STANDALONE][-1].mode == ModuleState.MODE_OFF

    # diagnostics per hosted module: its own frames, the others' counted as foreign, and the
    # bus load of the shared bus close to what the standalone driver measures on the same bus
    time.sleep(2.5)
    standalone_values = observer.diagnostic_values(STANDALONE)
    for module in HOSTED:
        values = observer.diagnostic_values(module)
        assert set(values) == set(standalone_values)
        assert int(values["rx_frames"]) > 0 and int(values["state_frames"]) > 0
        assert int(values["foreign_frames"]) > 0
        assert float(values["cycle_rate_hz"]) == pytest.approx(RATE, rel=0.2)
        load, reference_load = float(values["bus_load"]), float(standalone_values["bus_load"])
        assert reference_load > 0.0
        assert load == pytest.approx(reference_load, rel=0.3)
    assert container.alive() and standalone.alive(), container.output()
