"""The pure parts of the user-facing commands: names, strategies, tables, rates,
progress, the bus port of a bring-up, the demo's output and provenance. No graph, no rclpy.init.
"""

from __future__ import annotations

import argparse
import io
import re
from pathlib import Path
from types import SimpleNamespace

import pytest
from mrr_bringup.bringup import (
    BUS_PORT_BASE,
    GraphConfigError,
    can_port_for_domain,
    domain_id,
    load_graph,
    with_can_port,
)
from mrr_bringup.commands import module as module_cmd
from mrr_bringup.commands import open_door, state
from mrr_bringup.commands.echo import topic_name
from mrr_bringup.commands.topics import is_hidden
from mrr_bringup.exceptions import MrrError
from mrr_bringup.node_names import UnknownModule, module_name, modules_offering
from mrr_bringup.progress import DoorProgress, StageLog
from mrr_bringup.topic_tools import (
    RateEstimator,
    UnknownType,
    format_columns,
    import_type,
    message_yaml,
    subscription_qos,
    to_plain,
)

from mrr_bringup import cli, hints

ROOT = Path(__file__).resolve().parents[3]
CONFIG = ROOT / "src" / "mrr_bringup" / "config"


# ------------------------------------------------------------------ names
@pytest.mark.parametrize("text", ["shoulder", "/mrr/shoulder", "mrr/shoulder", "/mrr/shoulder/"])
def test_every_spelling_of_a_module_resolves_to_it(text: str) -> None:
    assert module_name(text) == "shoulder"


@pytest.mark.parametrize("text", ["/other/shoulder", "/mrr/shoulder/set_mode", "", "2x", "a b"])
def test_a_name_that_is_not_a_module_node_is_refused_with_the_expected_forms(text: str) -> None:
    with pytest.raises(UnknownModule, match=r"expected e\.g\. shoulder or /mrr/shoulder"):
        module_name(text)


def test_running_modules_are_the_servers_not_the_clients() -> None:
    servers = [
        ("shoulder", ["/mrr/shoulder/set_mode", "/mrr/shoulder/home"]),
        ("wrist", ["/mrr/wrist/set_mode"]),
        ("supervisor", ["/mrr/supervisor/get_parameters"]),  # no set_mode: not a module
        ("mrr_mode", ["/mrr/elbow/set_mode"]),  # a node that serves another's name: no
    ]
    assert modules_offering(servers, "set_mode") == ["shoulder", "wrist"]
    error = UnknownModule("elbowx", "is not running", ["wrist", "shoulder"])
    assert str(error) == "module 'elbowx' is not running; running modules: shoulder, wrist"
    assert "is `./mrr bringup` running?" in str(UnknownModule("x", "is not running", []))


# ------------------------------------------------------------------ strategies
def _comment_strategies(path: Path, field: str) -> set[str]:
    line = next(ln for ln in path.read_text().splitlines() if re.match(rf"string {field}\b", ln))
    return set(re.findall(r'"([a-z_]+)"', line.split("#", 1)[1]))


def test_cli_service_message_and_readme_list_the_drivers_strategies() -> None:
    from mrr_joint_driver.driver_core import DRIVER_STRATEGIES as CORE
    from mrr_joint_driver.strategies import DRIVER_STRATEGIES, STRATEGY_HELP

    assert CORE == DRIVER_STRATEGIES and "torque_loop" in DRIVER_STRATEGIES
    strategy = next(
        a
        for a in cli.build_parser()._subparsers._group_actions[0].choices["mode"]._actions
        if a.dest == "strategy"
    )
    assert tuple(strategy.choices) == DRIVER_STRATEGIES
    assert set(STRATEGY_HELP) == set(DRIVER_STRATEGIES)
    msgs = ROOT / "src" / "mrr_msgs"
    assert _comment_strategies(msgs / "srv" / "SetMode.srv", "passive_strategy") == set(
        DRIVER_STRATEGIES
    )
    assert _comment_strategies(msgs / "msg" / "ModuleState.msg", "passive_strategy") == set(
        DRIVER_STRATEGIES
    )
    readme = (ROOT / "README.md").read_text()
    listed = re.search(r"PASSIVE strategies \(`--strategy`.*?\): (.*?) \(", readme, re.S)
    assert listed is not None
    assert set(re.findall(r"`([a-z_]+)`", listed.group(1))) == set(DRIVER_STRATEGIES)


def test_mode_accepts_torque_loop() -> None:
    args = cli.build_parser().parse_args(
        ["mode", "/mrr/shoulder", "passive", "--strategy", "torque_loop"]
    )
    assert (args.node, args.mode, args.strategy) == ("/mrr/shoulder", "passive", "torque_loop")


# ------------------------------------------------------------------ state table
def _module_state(**kw):
    base = dict(
        module="shoulder", mode=1, firmware_mode=1, position=0.5, velocity=-0.25, torque=3.0,
        torque_command=4.5, status=1 | 2, fault_code=0, fault_message="",
    )  # fmt: skip
    base.update(kw)
    return SimpleNamespace(**base)


def test_state_rows_name_flags_and_faults_from_the_message() -> None:
    from mrr_msgs.msg import ModuleState

    modes = state.constants(ModuleState, "MODE_")
    flags = state.constants(ModuleState, "STATUS_")
    faults = state.constants(ModuleState, "FAULT_")
    assert modes[ModuleState.MODE_PASSIVE] == "passive"
    assert flags[ModuleState.STATUS_MODULE_LOST] == "module_lost"
    (row,) = state.rows_from_module_state("shoulder", _module_state(), 10.0, modes)
    cells = state.cells(row, 10.5, modes, flags, faults)
    assert cells == [
        "shoulder", "position", "position", "+0.5000", "-0.2500", "+3.000", "+4.500",
        "brake_engaged,homed", "-", "0.50 s",
    ]  # fmt: skip
    faulted = _module_state(mode=5, fault_code=1, fault_message="silent for 600 ms", status=16)
    (row,) = state.rows_from_module_state("shoulder", faulted, 10.0, modes)
    cells = state.cells(row, 12.0, modes, flags, faults)
    assert cells[1] == "fault" and cells[7] == "watchdog_tripped"
    assert cells[8] == "host_watchdog: silent for 600 ms" and cells[9] == "stale"


def test_the_wrist_node_gives_a_row_per_joint_and_unknown_names_list_the_joints() -> None:
    motor = SimpleNamespace(firmware_mode=2)
    wrist = SimpleNamespace(
        joint_names=["wrist_yaw", "wrist_pitch"], mode=3, position=[0.1, 0.2],
        velocity=[0.0, 0.0], torque=[1.0, 2.0], torque_command=[0.5, 0.6], status=0,
        fault_code=0, fault_message="", motors=[motor, motor],
    )  # fmt: skip
    rows = state.rows_from_wrist_state("wrist", wrist, 0.0, {2: "torque"})
    assert [(r.joint, r.node, r.position, r.firmware_mode) for r in rows] == [
        ("wrist_yaw", "wrist", 0.1, "torque/torque"),
        ("wrist_pitch", "wrist", 0.2, "torque/torque"),
    ]
    (shoulder,) = state.rows_from_module_state("shoulder", _module_state(), 0.0, {})
    everything = [shoulder, *rows]
    assert state.select(everything, ["wrist"]) == rows
    assert state.select(everything, ["wrist_pitch", "shoulder"]) == [shoulder, rows[1]]
    with pytest.raises(UnknownModule, match="running modules: shoulder, wrist_pitch, wrist_yaw"):
        state.select(everything, ["elbow"])
    ordered = sorted(everything, key=state.order_key(["shoulder", "wrist_yaw", "wrist_pitch"]))
    assert [r.joint for r in ordered] == ["shoulder", "wrist_yaw", "wrist_pitch"]


def test_plain_table_columns_line_up() -> None:
    text = format_columns(["a", "long"], [["xyz", "1"], ["q", "22"]])
    assert text.splitlines() == ["a    long", "---  ----", "xyz  1", "q    22"]


# ------------------------------------------------------------------ echo / topics
def test_rates_over_a_window_and_silence() -> None:
    est = RateEstimator(window=1.0)
    for i in range(251):
        est.add(i * 0.004)  # 250 Hz for 1 s
    assert est.rate() == pytest.approx(250.0)
    assert est.rate(now=5.0) == 0.0  # gone silent
    single = RateEstimator()
    single.add(1.0)
    assert single.rate() == 0.0


def test_subscription_qos_matches_every_publisher_and_takes_a_latched_sample() -> None:
    assert subscription_qos([(True, False), (False, False)]).reliable is False
    assert subscription_qos([(True, True)]).transient_local is True
    assert subscription_qos([(True, True), (True, False)]).transient_local is False
    assert subscription_qos([]).reliable is False


def test_message_yaml_keeps_the_fields_in_order_and_reads_back() -> None:
    import yaml

    from mrr_msgs.msg import DoorState

    msg = DoorState(angle=0.5, velocity=-0.125)
    msg.header.frame_id = "tool"
    msg.knob_wrench.force.y = -30.0
    text = message_yaml(msg)
    assert text.endswith("---")
    data = yaml.safe_load(text[:-3])
    assert list(data) == ["header", "angle", "velocity", "knob_wrench", "knob_force_peak"]
    assert data["knob_wrench"]["force"]["y"] == -30.0 and data["header"]["frame_id"] == "tool"
    assert to_plain(import_type("mrr_msgs/msg/DoorState")()) == to_plain(DoorState())


@pytest.mark.parametrize("name", ["nope/msg/Thing", "mrr_msgs/msg/Nope", "justaname"])
def test_unknown_types_are_reported(name: str) -> None:
    with pytest.raises(UnknownType):
        import_type(name)


def test_topic_names_and_hidden_topics() -> None:
    assert topic_name("mrr/shoulder/state") == "/mrr/shoulder/state"
    with pytest.raises(MrrError):
        topic_name("/")
    assert is_hidden("/mrr/open_door/_action/feedback") and not is_hidden("/mrr/shoulder/state")


# ------------------------------------------------------------------ home
def test_module_numbers_match_the_message() -> None:
    from mrr_msgs.msg import ModuleState

    assert module_cmd.MODE_POSITION == ModuleState.MODE_POSITION
    assert module_cmd.MODE_HOMING == ModuleState.MODE_HOMING
    assert module_cmd.MODE_FAULT == ModuleState.MODE_FAULT
    assert module_cmd.STATUS_HOMED == ModuleState.STATUS_HOMED


def test_homing_is_judged_when_it_ends() -> None:
    judge = module_cmd.homing_outcome
    assert judge(4, 0, "", True, 10.0) is None  # still homing
    assert judge(0, 0, "", False, 0.5) is None  # the request has not taken effect yet
    assert judge(1, 2, "", True, 20.0) == module_cmd.HomingOutcome(True, "homed; holding position")
    failed = judge(5, 0, "module fault 2: hard limit", True, 3.0)
    assert failed is not None and not failed.ok and "hard limit" in failed.text
    assert not judge(0, 0, "", True, 3.0).ok  # ended in OFF without the homed flag


# ------------------------------------------------------------------ open-door
def test_open_door_offers_the_goals_strategies_and_refuses_bad_goals() -> None:
    from mrr_msgs.action import OpenDoor

    assert set(open_door.STRATEGIES) == {
        getattr(OpenDoor.Goal, n) for n in dir(OpenDoor.Goal) if n.startswith("STRATEGY_")
    }
    ok = argparse.Namespace(pull_force=30.0, target_deg=30.0, radius_estimate=0.0)
    open_door.validate(ok)
    for bad in ({"pull_force": 0.0}, {"target_deg": 120.0}, {"radius_estimate": -1.0}):
        with pytest.raises(MrrError):
            open_door.validate(argparse.Namespace(**{**vars(ok), **bad}))
    text = open_door.feedback_detail(25.04, ["waist", "shoulder"], [3, 2])
    assert text == "pull  25.0 N  waist:pas shoulder:trq"
    assert open_door.yaw_of(0.0, 0.0, 0.3826834, 0.9238795) == pytest.approx(0.7853982, abs=1e-6)


# ------------------------------------------------------------------ progress
def test_plain_progress_prints_stage_changes_and_angle_steps() -> None:
    out = io.StringIO()
    progress = DoorProgress(30.0, label="[demo] force ", stream=out, tty=False)
    for stage, angle in [("approach", 0.0), ("approach", 0.0), ("pull", 1.0), ("pull", 7.4),
                         ("pull", 8.0), ("reposition", 12.0), ("release", 30.1)]:  # fmt: skip
        progress.update(stage, angle, "pull 25.0 N")
    progress.close()
    lines = out.getvalue().splitlines()
    stages = [re.search(r"stage (\w+)", ln).group(1) for ln in lines if " stage " in ln]
    assert stages == ["approach", "pull", "reposition", "release"]
    steps = [ln for ln in lines if " stage " not in ln]
    assert len(steps) == 3 and "7.40 deg" in steps[0]  # 5, 10, (15..30) each once
    assert all(ln.startswith("[demo] force ") for ln in lines)


def test_a_terminal_gets_a_bar() -> None:
    out = io.StringIO()
    progress = DoorProgress(30.0, stream=out, tty=True)
    progress.update("pull", 15.0, "pull 20.0 N")
    progress.close()
    text = out.getvalue()
    assert "stage pull" in text and "15.0/30 deg" in text


def test_stage_log_ignores_a_missing_angle() -> None:
    log = StageLog()
    assert log.step_line(float("nan")) is None
    assert log.stage_line("", 0.0) is None


# ------------------------------------------------------------------ bus port
def test_the_bus_port_follows_the_domain() -> None:
    assert domain_id({}) == 0
    assert domain_id({"ROS_DOMAIN_ID": "32"}) == 32
    with pytest.raises(GraphConfigError):
        domain_id({"ROS_DOMAIN_ID": "x"})
    assert can_port_for_domain(32) == BUS_PORT_BASE + 32 != 43113
    assert can_port_for_domain(32) != can_port_for_domain(33)


def test_every_bus_user_of_the_graph_gets_the_port() -> None:
    specs = with_can_port(load_graph(CONFIG / "graph.yaml"), 48005)
    by_name = {s.name: s for s in specs}
    assert dict(by_name["sim"].parameters)["can.port"] == 48005
    assert dict(by_name["arm_controller"].parameters)["can.port"] == 48005
    assert "can.port" not in dict(by_name["recorder"].parameters)
    command = by_name["arm_controller"].command("/x")
    assert command[-2:] == ["-p", "can.port:=48005"]  # after the params file: it wins


# ------------------------------------------------------------------ demo output
def test_demo_output_is_per_assembly_and_summary_says_what_ran() -> None:
    from mrr_bringup.demo import default_output, run_provenance

    root = Path("/r")
    assert default_output(root, None) == root / "results" / "demo"
    spherical = CONFIG / "graph_spherical.yaml"
    assert default_output(root, spherical) == root / "results" / "demo_thesis_arm_spherical"
    info = run_provenance(spherical)
    assert info["assembly"] == "thesis_arm_spherical"
    assert info["graph"] == str(spherical.resolve())
    assert re.fullmatch(r"[0-9a-f]{40}", info["git_commit"] or "")


# ------------------------------------------------------------------ hints
def test_hints_name_mrr_relative_to_the_users_directory(tmp_path: Path) -> None:
    assert hints.mrr_command("bag-info", "a b.mcap", cwd=tmp_path, root=str(tmp_path)) == (
        "./mrr bag-info 'a b.mcap'"
    )
    elsewhere = hints.mrr_command("state", cwd=Path("/"), root=str(tmp_path))
    assert elsewhere == f"{tmp_path.resolve()}/mrr state"
    assert hints.mrr_command("env", root="") == "mrr env"
