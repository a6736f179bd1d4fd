"""The example parameter files describe the six modules consistently and load into the node."""

from __future__ import annotations

import itertools
from pathlib import Path

import pytest
import rclpy
import yaml
from mrr_joint_driver.driver_core import DriverConfig
from mrr_joint_driver.joint_driver_node import JointDriverNode
from mrr_joint_driver.modules import MODULE_RATING, MODULES
from rclpy.parameter import Parameter

CONFIG = Path(__file__).resolve().parents[1] / "config"
ARM = CONFIG / "arm_modules.yaml"
_channels = itertools.count()


def test_arm_yaml_covers_the_six_modules_with_valid_values():
    data = yaml.safe_load(ARM.read_text())
    names = {key.split("/")[-1] for key in data}
    assert names == {"waist", "shoulder", "elbow", "wrist_m1", "wrist_m3", "gripper_roll"}
    node_ids = []
    for key, block in data.items():
        params = block["ros__parameters"]
        assert key == f"/mrr/{params['module']}"
        spec = MODULES[params["module"]]
        assert params["node_id"] == spec.node_id
        assert params["rated_torque"] == MODULE_RATING[params["module_type"]]
        assert params["can"]["interface"] == "udp_multicast"
        node_ids.append(params["node_id"])
        DriverConfig(  # raises on an invalid value
            module=params["module"],
            node_id=params["node_id"],
            rated_torque=params["rated_torque"],
            position_min=params["position_min"],
            position_max=params["position_max"],
            control_rate=params["control_rate"],
            passive_strategy=params["passive_strategy"],
        )
    assert len(set(node_ids)) == 6
    assert MODULES["waist"].rated_torque == MODULES["shoulder"].rated_torque == 150.0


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
            ],
        )
        spec = MODULES[module]
        assert node.config.node_id == spec.node_id
        assert node.config.rated_torque == spec.rated_torque
        assert node.config.position_max == pytest.approx(spec.position_max, abs=1e-8)
        assert node.get_parameter("module_type").value == spec.module_type
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown(context=context)


def test_one_timeout_policy_for_the_readme_pair_and_the_demo():
    """Defect 6 of issue 19: arm_modules.yaml allowed 6 ms (1.5 cycles). Now it sets no
    timeout (the driver's defaults apply), and the demo's graph sets only its documented
    exception (0.5 s for both watchdogs, until the real-time controller issue lands)."""
    bringup = Path(__file__).resolve().parents[2] / "mrr_bringup" / "config"
    defaults = DriverConfig("shoulder", 2, 150.0, -2.0, 2.0)
    # a silent module within 3 cycles + 20 ms; its own watchdog within 60 ms
    assert defaults.effective_module_timeout + defaults.period <= 3 * defaults.period + 0.020
    assert defaults.module_watchdog_timeout <= 0.060 - 0.002
    for path in (ARM, bringup / "joint_drivers.yaml", bringup / "joint_drivers_spherical.yaml"):
        for key, block in yaml.safe_load(path.read_text()).items():
            params = block["ros__parameters"]
            assert "module_timeout_cycles" not in params, (path.name, key)
            assert "module_hold_time" not in params, (path.name, key)
            if path is ARM:
                assert "module_timeout" not in params, key
                assert "module_watchdog_timeout" not in params, key
            else:
                assert params["module_timeout"] == params["module_watchdog_timeout"] == 0.5
