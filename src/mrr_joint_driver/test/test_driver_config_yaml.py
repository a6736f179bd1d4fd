"""The example parameter files describe the six modules consistently and load into the node."""

from __future__ import annotations

import itertools
import os
from pathlib import Path

import mrr_description
import pytest
import rclpy
import yaml
from mrr_joint_driver.driver_core import DriverConfig
from mrr_joint_driver.joint_driver_node import JointDriverNode
from mrr_model.modules import module_class, module_table
from rclpy.parameter import Parameter

CONFIG = Path(__file__).resolve().parents[1] / "config"
ARM = CONFIG / "arm_modules.yaml"
_channels = itertools.count()


#: Facts of a module that only the robot description may state.
DESCRIPTION_FACTS = {
    "module",
    "node_id",
    "module_type",
    "rated_torque",
    "position_min",
    "position_max",
}


def test_arm_yaml_holds_only_shared_settings_and_no_module_facts():
    """One source for each fact: the params file has one ``/**:`` block and repeats nothing of
    the description (node ids, classes, ratings, limits)."""
    data = yaml.safe_load(ARM.read_text())
    assert list(data) == ["/**"]
    params = data["/**"]["ros__parameters"]
    assert not DESCRIPTION_FACTS & set(params)
    assert params["assembly"] == "thesis_arm"
    assert params["can"]["interface"] == "udp_multicast"
    DriverConfig(  # raises on an invalid value
        module="shoulder",
        node_id=2,
        rated_torque=150.0,
        position_min=-1.0,
        position_max=1.0,
        control_rate=params["control_rate"],
        passive_strategy=params["passive_strategy"],
    )


def test_the_module_table_is_the_description():
    arm = mrr_description.get_assembly("thesis_arm")
    table = module_table("thesis_arm")
    assert list(table) == ["waist", "shoulder", "elbow", "wrist_m1", "wrist_m3", "gripper_roll"]
    for m in arm.can_modules:
        spec = table[m.name]
        assert (spec.node_id, spec.module_type, spec.rated_torque) == (
            m.node_id,
            m.module_class,
            m.rated_torque,
        )
        assert (spec.position_min, spec.position_max) == (m.lower, m.upper)
    assert table["waist"].rated_torque == table["shoulder"].rated_torque == 150.0
    assert module_class("large").rated_torque == 150.0
    assert module_class("mrr2").nominal_friction.direction(-1).static == pytest.approx(19.6)


@pytest.mark.parametrize("module", ["shoulder", "gripper_roll"])
def test_node_loads_the_params_file(module):
    context = rclpy.context.Context()
    rclpy.init(context=context)
    node = None
    try:
        node = JointDriverNode(
            context=context,
            cli_args=[
                "--ros-args",
                "-r",
                f"__node:={module}",
                "-r",
                "__ns:=/mrr",
                "--params-file",
                str(ARM),
            ],
            parameter_overrides=[
                Parameter("can.interface", value="virtual"),
                Parameter("can.channel", value=f"test_driver_config_yaml_{next(_channels)}"),
                # the file's 60 would move every thread of this test process to SCHED_FIFO
                # 59 for the rest of the session, above everything else on the machine
                Parameter("realtime_priority", value=0),
            ],
        )
        spec = module_table()[module]
        assert node.config.node_id == spec.node_id
        assert node.config.rated_torque == spec.rated_torque
        assert node.config.position_max == pytest.approx(spec.position_max, abs=1e-8)
        assert node.get_parameter("module_type").value == spec.module_type
        assert os.sched_getscheduler(0) == os.SCHED_OTHER  # the test process is left as it was
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown(context=context)


def test_one_timeout_policy_for_the_readme_pair_and_the_demo():
    """arm_modules.yaml once allowed 6 ms (1.5 cycles), and the demo's graphs 0.5 s for both
    watchdogs while the force loop ran over three processes. Now neither sets a timeout: the
    driver's defaults apply to the README's pair and to the arm controller of the demo."""
    bringup = Path(__file__).resolve().parents[2] / "mrr_bringup" / "config"
    defaults = DriverConfig("shoulder", 2, 150.0, -2.0, 2.0)
    # a silent module within 3 cycles + 35 ms; its own watchdog within 60 ms
    assert defaults.effective_module_timeout + defaults.period <= 3 * defaults.period + 0.035
    assert defaults.module_watchdog_timeout <= 0.060 - 0.002
    params = yaml.safe_load(ARM.read_text())["/**"]["ros__parameters"]
    timeouts = ("module_timeout_cycles", "module_hold_time", "module_timeout")
    for key in (*timeouts, "module_watchdog_timeout"):
        assert key not in params, key
    for graph in ("graph.yaml", "graph_spherical.yaml"):
        processes = yaml.safe_load((bringup / graph).read_text())["processes"]
        (controller,) = [p for p in processes if p["executable"] == "arm_controller"]
        assert not [p for p in processes if p["executable"] == "joint_driver_container"]
        overrides = controller.get("parameters", {})
        for key in (*timeouts, "module_watchdog_timeout"):
            assert key not in overrides, (graph, key)
