"""The user-facing commands against real processes: module_sim and joint drivers.

Every test starts its own module_sim and driver on the emulated bus of its ROS domain (the port
`./mrr bringup` derives from it), runs `./mrr ...` as a user types it, and stops everything.
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DRIVER_ARGS = (
    "-p", "control_rate:=50.0", "-p", "module_timeout:=0.5",
    "-p", "module_watchdog_timeout:=0.5", "-p", "torque_loop:=true",
)  # fmt: skip


def can_port_for_domain(domain: int) -> int:
    """The bus port of `./mrr bringup` in ``domain`` (imported late: the module is under test)."""
    from mrr_bringup.bringup import can_port_for_domain as port_of

    return port_of(domain)


def _mrr(*args: str, domain: str | None = None, timeout: float = 60) -> subprocess.CompletedProcess:
    env = dict(os.environ, MRR_SKIP_SETUP="1")
    if domain is not None:
        env["ROS_DOMAIN_ID"] = domain
    return subprocess.run(
        [str(ROOT / "mrr"), *args], capture_output=True, text=True, timeout=timeout,
        check=False, env=env, cwd=ROOT,
    )  # fmt: skip


def _paste(hint: str) -> subprocess.CompletedProcess:
    """Run a printed hint as a user pastes it into a shell in the checkout."""
    return subprocess.run(
        ["bash", "-c", hint], capture_output=True, text=True, timeout=60, check=False, cwd=ROOT,
        env=dict(os.environ, MRR_SKIP_SETUP="1"),
    )  # fmt: skip


def _hint(text: str) -> str:
    found = re.findall(r"`([^`]+)`", text)
    assert found, f"no hint in {text!r}"
    return found[-1]


def _until_mode(module: str, mode: str, deadline: float, domain: str | None = None):
    """`./mrr mode` until the driver has connected (and start-up faults are cleared)."""
    result = _mrr("mode", module, mode, "--timeout", "5", domain=domain)
    while result.returncode != 0 and time.monotonic() < deadline:
        time.sleep(0.5)
        if "clear_fault first" in result.stderr:
            _mrr("clear-fault", module, domain=domain)
        result = _mrr("mode", module, mode, "--timeout", "5", domain=domain)
    return result


@pytest.fixture
def shoulder(process_group, isolated_ros_env):
    port = str(can_port_for_domain(int(isolated_ros_env)))
    process_group.start("mrr_sim", "module_sim", "--port", port, "--module", "shoulder:2:large")
    process_group.start(
        "mrr_joint_driver", "joint_driver", "--ros-args", "-r", "__ns:=/mrr",
        "-r", "__node:=shoulder", "-p", f"can.port:={port}", *DRIVER_ARGS,
        name="driver_shoulder",
    )  # fmt: skip
    result = _until_mode("/mrr/shoulder", "position", time.monotonic() + 40)
    assert result.returncode == 0, result.stderr
    return process_group


@pytest.mark.graph
def test_names_strategies_state_echo_and_topics(shoulder) -> None:
    # the strategy the README recommends, through the full node name
    passive = _mrr("mode", "/mrr/shoulder", "passive", "--strategy", "torque_loop")
    assert passive.returncode == 0, passive.stderr
    assert passive.stdout.strip() == "shoulder: POSITION -> PASSIVE (strategy torque_loop)"
    relative = _mrr("mode", "mrr/shoulder", "position")
    assert relative.returncode == 0 and "PASSIVE -> POSITION" in relative.stdout
    unknown = _mrr("mode", "elbow", "position", "--timeout", "4")
    assert unknown.returncode == 1
    assert "module 'elbow' is not running; running modules: shoulder" in unknown.stderr
    # the state, as a table
    table = _mrr("state", "--once")
    assert table.returncode == 0, table.stderr
    header, _rule, row = table.stdout.splitlines()[:3]
    assert header.split()[:3] == ["joint", "mode", "fw"]
    assert row.split()[:3] == ["shoulder", "position", "position"]
    assert "brake_engaged" not in row  # released in POSITION
    missing = _mrr("state", "--once", "elbow")
    assert missing.returncode == 1 and "running modules: shoulder" in missing.stderr
    echo = _mrr("echo", "/mrr/shoulder/state", "--once")
    assert echo.returncode == 0, echo.stderr
    assert "module: shoulder" in echo.stdout and echo.stdout.rstrip().endswith("---")
    topics = _mrr("topics")
    line = next(ln for ln in topics.stdout.splitlines() if ln.startswith("/mrr/shoulder/state "))
    assert line.split()[1] == "mrr_msgs/msg/ModuleState"
    assert float(line.split()[3]) > 20.0  # 50 Hz driver
    # the hint of a missing topic works when pasted
    nope = _mrr("echo", "/nope", "--timeout", "1")
    assert nope.returncode == 1 and "Traceback" not in nope.stderr
    pasted = _paste(_hint(nope.stderr))
    assert pasted.returncode == 0 and "/mrr/shoulder/state" in pasted.stdout


@pytest.mark.graph
def test_home_waits_until_homing_ends(shoulder) -> None:
    from mrr_ros_common.background import BackgroundNode
    from rclpy.qos import qos_profile_sensor_data

    from mrr_msgs.msg import ModuleCommand, ModuleState

    watcher = BackgroundNode("home_test")
    try:
        pub = watcher.node.create_publisher(ModuleCommand, "/mrr/shoulder/command", 10)
        seen: dict[str, float] = {}
        watcher.node.create_subscription(
            ModuleState, "/mrr/shoulder/state",
            lambda m: seen.__setitem__("position", m.position), qos_profile_sensor_data,
        )  # fmt: skip

        def move_away() -> None:
            # POSITION to 1 rad, off the homing switch (at 0): homing then runs at 0.2 rad/s
            deadline = time.monotonic() + 15
            while seen.get("position", 0.0) < 0.95 and time.monotonic() < deadline:
                pub.publish(ModuleCommand(setpoint=1.0))
                time.sleep(0.02)
            assert seen["position"] >= 0.95

        move_away()
        started = time.monotonic()
        home = _mrr("home", "/mrr/shoulder")
        waited = time.monotonic() - started
        assert home.returncode == 0, home.stderr
        assert home.stdout.splitlines()[-1] == "shoulder: homed; holding position"
        assert waited > 4.0  # 1 rad back at 0.2 rad/s, not "homing started" at once
        after = _mrr("state", "--once", "shoulder").stdout.splitlines()[2].split()
        assert after[1] == "position" and "homed" in after[7]

        _until_mode("shoulder", "position", time.monotonic() + 10)
        move_away()
        quick = _mrr("home", "shoulder", "--no-wait")
        assert quick.returncode == 0 and quick.stdout.strip() == "shoulder: homing started"
        during = _mrr("state", "--once", "shoulder").stdout.splitlines()[2].split()
        assert during[1] == "homing"
    finally:
        watcher.close()


def _bringup(graph: Path, domain: str, log: Path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen(
        [str(ROOT / "mrr"), "bringup", "--config", str(graph), *extra],
        stdout=log.open("w"), stderr=subprocess.STDOUT, start_new_session=True, cwd=ROOT,
        env=dict(os.environ, MRR_SKIP_SETUP="1", ROS_DOMAIN_ID=domain),
    )  # fmt: skip


def _stop(popen: subprocess.Popen) -> None:
    from mrr_ros_common.process_group import stop_process_groups

    stop_process_groups([popen], timeout=15.0)


_DRIVER = """
  - name: shoulder
    package: mrr_joint_driver
    executable: joint_driver
    namespace: /mrr
    parameters: {control_rate: 50.0, module_timeout: 0.5, module_watchdog_timeout: 0.5}
"""


@pytest.mark.graph
def test_two_bringups_in_two_domains_do_not_share_a_bus(
    tmp_path: Path, isolated_ros_env, process_group
) -> None:
    """A shoulder driver brought up in domain A and one in domain B; A's module on A's bus.

    The module (module_sim, not a node, so started beside the bring-up) is on the port of
    domain A. B's driver must not reach it. With B's bring-up given A's port (what every
    bring-up had before: python-can's 43113), it does, and finds A's driver on the module's
    ids (a bus conflict): the check can fail.
    """
    alone = tmp_path / "driver_only.yaml"
    alone.write_text("processes:" + _DRIVER)
    domain_a, domain_b = isolated_ros_env, str(230 + int(isolated_ros_env) % 3)
    port_a = str(can_port_for_domain(int(domain_a)))
    process_group.start("mrr_sim", "module_sim", "--port", port_a, "--module", "shoulder:2:large")
    a = _bringup(alone, domain_a, tmp_path / "a.log")
    b = _bringup(alone, domain_b, tmp_path / "b.log")
    c = None
    try:
        reached = _until_mode("shoulder", "position", time.monotonic() + 40, domain=domain_a)
        assert reached.returncode == 0, reached.stderr
        assert f"UDP port {port_a}" in (tmp_path / "a.log").read_text()
        time.sleep(2.0)  # B's driver had every chance to hear A's module
        isolated = _mrr("mode", "shoulder", "off", "--timeout", "10", domain=domain_b)
        assert isolated.returncode == 1
        assert "no frames from module node 2 yet" in isolated.stderr, isolated.stderr
        assert "module_lost" in _mrr("state", "--once", domain=domain_b).stdout
        _stop(b)
        c = _bringup(alone, domain_b, tmp_path / "c.log", "--can-port", port_a)
        # the same bus: C's driver hears A's module, and A's driver commanding it on the same
        # ids, so it declares a bus conflict (two hosts on one module) instead of staying mute
        deadline, table = time.monotonic() + 30, ""
        while "bus_conflict" not in table and time.monotonic() < deadline:
            time.sleep(1.0)
            table = _mrr("state", "--once", domain=domain_b).stdout
        assert "bus_conflict" in table, table
    finally:
        for p in (a, b, c):
            if p is not None:
                _stop(p)
    for p in (a, b, c):
        assert p is not None and p.returncode is not None


def test_hints_are_quoted_for_the_shell(tmp_path: Path) -> None:
    from mrr_bringup.hints import mrr_command

    path = tmp_path / "a bag" / "x.mcap"
    assert shlex.split(mrr_command("bag-info", "--recover", path, root=str(ROOT)))[-1] == str(path)


@pytest.mark.graph
def test_echo_gets_the_latched_door_estimate_published_before_it_started() -> None:
    """The supervisor's door estimate is latched, so `echo` after a task shows the last one."""
    from mrr_ros_common.background import BackgroundNode
    from mrr_supervisor.supervisor_node import ESTIMATE_QOS
    from rclpy.qos import DurabilityPolicy

    from mrr_msgs.msg import DoorState

    assert ESTIMATE_QOS.durability == DurabilityPolicy.TRANSIENT_LOCAL
    publisher = BackgroundNode("estimate_test")
    try:
        pub = publisher.node.create_publisher(
            DoorState, "/mrr/supervisor/door_estimate", ESTIMATE_QOS
        )
        pub.publish(DoorState(angle=0.5236))  # the end of a task; nothing follows
        echo = _mrr("echo", "/mrr/supervisor/door_estimate", "--once", timeout=30)
        assert echo.returncode == 0, echo.stderr
        assert "angle: 0.5236" in echo.stdout
    finally:
        publisher.close()
