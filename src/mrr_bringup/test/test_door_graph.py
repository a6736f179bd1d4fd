"""The default graph: its parameters agree with the description, and it comes up end to end.

The configuration tests read the params files of ``src/mrr_bringup/config`` and compare them
with ``mrr_description`` (node ids, module classes, ratings, limits) and with the packages' own
params files. The bring-up test starts the real executables (sim, six joint drivers over CAN
UDP multicast with TTL 0, the wrist node, the supervisor) on a CAN port of its own and checks
that the supervisor aggregates every URDF joint into ``/joint_states`` from the drivers' states,
i.e. that sim -> CAN -> drivers -> wrist -> supervisor is wired.
"""

from __future__ import annotations

import math
import os
import time
from pathlib import Path

import mrr_description
import pytest
import rclpy
import yaml
from mrr_bringup.bringup import Graph, load_graph
from mrr_bringup.demo import DemoError, RunSpec, graph_for_run
from mrr_sim.scenario import WAIST_START_DEG, DoorCase, cart_placement, knob_pose_in_base
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

REPO = Path(__file__).resolve().parents[3]
CONFIG = REPO / "src" / "mrr_bringup" / "config"
#: The graph config of each assembly that has one.
GRAPHS = {"thesis_arm": "graph.yaml", "thesis_arm_spherical": "graph_spherical.yaml"}


def _params(path: Path) -> dict[str, dict]:
    data = yaml.safe_load(path.read_text())
    return {node: section["ros__parameters"] for node, section in data.items()}


@pytest.mark.parametrize(("hinge_side", "expected"), [("left", -1), ("right", 1)])
def test_the_position_baseline_is_told_the_mirrored_doors_hinge_side(
    tmp_path: Path, hinge_side: str, expected: int
) -> None:
    """The hosted supervisor resolves its ``task.hinge_side`` from the arm controller's command
    line as the controller hands it on (``hosted_node_args``): the mirrored door's run file,
    after the supervisor's own params file, wins; the thesis door keeps the file's -1."""
    from mrr_joint_driver.driver_container import hosted_node_args
    from rclpy.node import Node

    run = RunSpec("mirror_test", "position", DoorCase(hinge_side=hinge_side))
    specs = graph_for_run(CONFIG / "graph.yaml", run, tmp_path / "bag", 7, (0.0, 0.0, 0.0),
                          work_dir=tmp_path / "work")  # fmt: skip
    (controller,) = [s for s in specs if s.executable == "arm_controller"]
    args = hosted_node_args(controller.command("arm_controller"))
    context = rclpy.context.Context()
    rclpy.init(args=[], context=context)
    try:
        node = Node("supervisor", namespace="/mrr", context=context, cli_args=args,
                    use_global_arguments=False)  # fmt: skip
        assert node.declare_parameter("task.hinge_side", 0).value == expected
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
    with pytest.raises(DemoError, match="work directory"):
        graph_for_run(CONFIG / "graph.yaml", RunSpec("x", "position", DoorCase(hinge_side="right")),
                      tmp_path / "bag2", 7, (0.0, 0.0, 0.0))  # fmt: skip


#: What only the robot description says about a module.
DESCRIPTION_FACTS = {"node_id", "module_type", "rated_torque", "position_min", "position_max"}


@pytest.mark.parametrize("assembly", sorted(GRAPHS))
def test_each_node_reads_its_own_package_params_file_and_no_module_facts(assembly: str) -> None:
    """One params file per node, in its own package; the graph repeats no module fact."""
    graph = {s.executable: s for s in load_graph(CONFIG / GRAPHS[assembly])}
    (params_file,) = graph["sim"].params_files
    assert params_file.resolve() == REPO / "src" / "mrr_sim" / "config" / params_file.name
    # the arm controller's nodes: each package's own params file, the drivers' first
    controller = graph["arm_controller"]
    owners = ["mrr_joint_driver", "mrr_wrist", "mrr_supervisor"]
    if assembly == "thesis_arm_spherical":
        owners.remove("mrr_wrist")  # no DAUJ wrist: no wrist node
    assert [f.resolve().parent.parent.name for f in controller.params_files] == owners
    for params_file, package in zip(controller.params_files, owners, strict=True):
        assert params_file.resolve() == REPO / "src" / package / "config" / params_file.name
    drivers = controller
    overrides = dict(drivers.parameters)
    assert not DESCRIPTION_FACTS & set(overrides)
    assert "modules" not in overrides  # the controller drives the assembly's CAN modules
    assert overrides.get("assembly", "thesis_arm") == assembly
    for section in _params(drivers.params_files[0]).values():
        assert not DESCRIPTION_FACTS & set(section)


def test_knob_pose_is_reachable_and_normal_to_the_door() -> None:
    """The perception stand-in: App. B placement puts the knob where the arm starts, for the
    default placement (waist WAIST_START_DEG) and the thesis's waist 0 alike."""
    from mrr_sim.door import DoorParams
    from mrr_sim.world import app_b_placement
    from mrr_supervisor.model import ArmModel

    arm = mrr_description.get_assembly("thesis_arm")
    model = ArmModel(arm.urdf())
    for door in (RunSpec("t", "force").door, DoorCase(waist_start_deg=0.0)):
        cart = cart_placement(door)
        knob = knob_pose_in_base(cart, door.knob_radius, 1.01)
        # the sim's start (sim_node arm.waist_start): App. B, waist turned, wrist yaw back
        q0 = dict(app_b_placement(arm, DoorParams()).joints)
        q0["waist"] = math.radians(door.waist_start_deg)
        q0["wrist_yaw"] = -math.radians(door.waist_start_deg)
        tool = model.tool_pose([q0[n] for n in model.joint_names])
        # Exact at waist 0; turned, the start is 2 mm and 0.6 deg off (the wrist yaw axis
        # tilts with the wrist pitch), and the approach's IK takes the gripper the rest.
        exact = door.waist_start_deg == 0.0
        assert knob[:3, 3] == pytest.approx(tool[:3, 3], abs=1e-6 if exact else 3e-3), door
        # the gripper axis into the door
        assert knob[:3, 1] == pytest.approx(tool[:3, 1], abs=1e-6 if exact else 0.02), door
    assert RunSpec("t", "force").door.waist_start_deg == WAIST_START_DEG


@pytest.mark.parametrize("assembly", sorted(GRAPHS))
def test_graph_comes_up_and_joint_states_aggregate_every_joint(
    tmp_path: Path, assembly: str
) -> None:
    """The graph of each assembly (the DAUJ arm, and the spherical-wrist variant with no wrist
    node) comes up from its config alone and serves every joint of its description."""
    try:
        import msgpack  # noqa: F401
    except ImportError:
        pytest.fail(
            "python-can's udp_multicast interface needs msgpack, which is not installed; "
            "add msgpack to requirements/lock.txt"
        )
    graph_file = CONFIG / GRAPHS[assembly]
    run = RunSpec("graph_test", "force")
    specs = [
        s
        for s in graph_for_run(
            graph_file,
            run,
            tmp_path / "bag",
            43900 + os.getpid() % 97,
            cart_placement(run.door, assembly),
        )
        if s.executable != "recorder"
    ]
    graph = Graph(specs, log_dir=tmp_path / "logs", out=(tmp_path / "graph.log").open("w"))
    context = rclpy.context.Context()
    rclpy.init(context=context)
    node = rclpy.create_node("graph_test", context=context)
    seen: list[JointState] = []
    node.create_subscription(
        JointState,
        "/joint_states",
        seen.append,
        QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT),
    )
    joints = mrr_description.get_assembly(assembly).joint_names
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        graph.start()
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
            assert graph.first_exited() is None, f"{graph.first_exited()} exited; see logs"
            if seen and list(seen[-1].name) == list(joints):
                break
        assert seen, "no /joint_states from the supervisor within 60 s"
        assert list(seen[-1].name) == list(joints)
    finally:
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
        rclpy.shutdown(context=context)
        graph.stop()
