"""Bring-up: graph-file validation (pure) and supervision of real processes."""

from __future__ import annotations

import io
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest
from mrr_bringup.bringup import Graph, GraphConfigError, ProcessSpec, load_graph, with_assembly

ROOT = Path(__file__).resolve().parents[3]


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "graph.yaml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("processes: []", "non-empty list under 'processes'"),
        ("processes: [3]", "processes[0] must be a mapping"),
        ("processes:\n  - {package: a}", "'executable' must be a non-empty string"),
        ("processes:\n  - {package: a, executable: b, colour: red}", "unknown field(s) colour"),
        (
            "processes:\n  - {package: a, executable: b}\n  - {package: c, executable: b}",
            "duplicate process names: b",
        ),
        ("processes:\n  - {package: a, executable: b, params_files: [nope.yaml]}", "not found"),
        ("processes: [unclosed", "not valid YAML"),
        ("processes:\n  - {package: a, executable: b, nice: 40}", "integer -20..19, not 40"),
        ("processes:\n  - {package: a, executable: b, nice: low}", "integer -20..19, not 'low'"),
        (
            "processes:\n  - {package: a, executable: b, realtime_priority: 120}",
            "'realtime_priority' must be an integer 0..99 (0: off), not 120",
        ),
        (
            "processes:\n  - {package: a, executable: b, realtime_priority: true}",
            "'realtime_priority' must be an integer 0..99",
        ),
    ],
)
def test_malformed_graph_files_are_explained(tmp_path: Path, text: str, message: str) -> None:
    with pytest.raises(GraphConfigError, match=None) as info:
        load_graph(_write(tmp_path, text))
    assert message in str(info.value)


def test_missing_graph_file_is_explained(tmp_path: Path) -> None:
    with pytest.raises(GraphConfigError, match="graph file not found"):
        load_graph(tmp_path / "absent.yaml")


def test_command_line_carries_name_namespace_params_and_files(tmp_path: Path) -> None:
    params = tmp_path / "p.yaml"
    params.write_text("{}")
    specs = load_graph(
        _write(
            tmp_path,
            "processes:\n"
            "  - name: shoulder\n    package: mrr_joint_driver\n    executable: joint_driver\n"
            "    namespace: /mrr\n    params_files: [p.yaml]\n"
            "    parameters: {node_id: 2, enabled: true, gains: [1.0, 2.0]}\n",
        )
    )
    assert specs[0].command("/x/joint_driver") == [
        "/x/joint_driver", "--ros-args", "-r", "__node:=shoulder", "-r", "__ns:=/mrr",
        "--params-file", str(params.resolve()),
        "-p", "node_id:=2", "-p", "enabled:=true", "-p", "gains:=[1.0, 2.0]",
    ]  # fmt: skip


def _peer(name: str, timeout: float) -> ProcessSpec:
    return ProcessSpec(
        name=name,
        package="mrr_bringup",
        executable="selftest_peer",
        arguments=("server", "--timeout", str(timeout)),
    )


@pytest.mark.graph
def test_when_one_process_dies_the_rest_are_stopped_and_it_is_named(tmp_path: Path) -> None:
    out = io.StringIO()
    graph = Graph([_peer("long", 60), _peer("short", 1)], log_dir=tmp_path, out=out)
    started = time.monotonic()
    result = graph.run(duration=30)
    assert result.first_to_exit == "short"
    assert result.exit_codes["short"] == 1  # the server gives up without a client
    assert result.exit_codes["long"] is not None  # stopped, not left running
    assert time.monotonic() - started < 25
    text = out.getvalue()
    assert "[bringup] process 'short' exited with code 1; stopped the rest: long (exit" in text
    assert "[short] selftest server: no peer answered" in text
    assert (tmp_path / "short.log").read_text().startswith("selftest server")


def test_the_death_report_says_who_commands_the_modules_now() -> None:
    from mrr_bringup.bringup import death_report

    codes = {"sim": 0, "arm_controller": -9, "recorder": 0}
    killed = death_report("arm_controller", codes, ["arm_controller"], held=set())
    assert killed == (
        "[bringup] process 'arm_controller' exited with code -9 (SIGKILL); nothing commands "
        "the modules it drove any more: their own watchdogs hold them, then brake; stopped "
        "the rest: sim (exit 0), recorder (exit 0)"
    )
    codes = {"sim": 1, "arm_controller": 0, "recorder": 0}
    sim = death_report("sim", codes, ["arm_controller"], held={"arm_controller"})
    assert sim.endswith(
        "'sim' exited with code 1; stopped the rest: arm_controller held its modules, then "
        "stopped (exit 0), recorder (exit 0)"
    )
    silent = death_report("sim", codes, ["arm_controller"], held=set())
    assert "arm_controller stopped, reporting no hold (exit 0)" in silent


@pytest.mark.graph
def test_a_process_runs_at_its_niceness(tmp_path: Path) -> None:
    from dataclasses import replace

    nicer = os.getpriority(os.PRIO_PROCESS, 0) + 3  # raising niceness needs no privilege
    graph = Graph(
        [replace(_peer("nice", 20), nice=min(19, nicer)), _peer("plain", 20)],
        log_dir=tmp_path,
        out=io.StringIO(),
    )
    try:
        graph.start()
        pids = {run.spec.name: run.popen.pid for run in graph._running}
        assert os.getpriority(os.PRIO_PROCESS, pids["nice"]) == min(19, nicer)
        assert os.getpriority(os.PRIO_PROCESS, pids["plain"]) == os.getpriority(os.PRIO_PROCESS, 0)
    finally:
        graph.stop()


@pytest.mark.graph
def test_a_process_runs_at_its_realtime_priority_or_is_told_why_not(tmp_path: Path, capsys) -> None:
    from dataclasses import replace

    graph = Graph(
        [replace(_peer("fifo", 20), realtime_priority=7), _peer("plain", 20)],
        log_dir=tmp_path,
        out=io.StringIO(),
    )
    try:
        graph.start()
        pids = {run.spec.name: run.popen.pid for run in graph._running}
        warned = "cannot run 'fifo' at SCHED_FIFO 7" in capsys.readouterr().err
        if warned:  # an unprivileged host: the process runs at normal priority
            assert os.sched_getscheduler(pids["fifo"]) == os.SCHED_OTHER
        else:
            assert os.sched_getscheduler(pids["fifo"]) == os.SCHED_FIFO
            assert os.sched_getparam(pids["fifo"]).sched_priority == 7
        assert os.sched_getscheduler(pids["plain"]) == os.SCHED_OTHER
    finally:
        graph.stop()


@pytest.mark.graph
def test_ctrl_c_stops_the_whole_graph_cleanly(tmp_path: Path) -> None:
    config = _write(
        tmp_path,
        "processes:\n"
        "  - {name: a, package: mrr_bringup, executable: selftest_peer, arguments: [server]}\n"
        "  - {name: b, package: mrr_bringup, executable: selftest_peer, arguments: [server]}\n",
    )
    env = dict(os.environ, MRR_SKIP_SETUP="1")
    proc = subprocess.Popen(
        [
            str(ROOT / "mrr"),
            "bringup",
            "--config",
            str(config),
            "--log-dir",
            str(tmp_path / "logs"),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=env,
    )
    try:
        time.sleep(3.0)
        assert proc.poll() is None
        proc.send_signal(signal.SIGINT)
        output, _ = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, output
    assert "Traceback" not in output
    assert sorted(p.name for p in (tmp_path / "logs").iterdir()) == ["a.log", "b.log"]


def test_bringup_reports_an_unknown_executable_before_starting_anything(tmp_path: Path) -> None:
    config = _write(tmp_path, "processes:\n  - {package: mrr_bringup, executable: nope}\n")
    env = dict(os.environ, MRR_SKIP_SETUP="1")
    result = subprocess.run(
        [str(ROOT / "mrr"), "bringup", "--config", str(config)],
        capture_output=True, text=True, env=env, timeout=30, check=False,
    )  # fmt: skip
    assert result.returncode == 1
    assert "has no executable 'nope'" in result.stderr
    assert "Traceback" not in result.stderr


GRAPH = Path(__file__).resolve().parents[1] / "config" / "graph.yaml"


def _params(spec: ProcessSpec) -> dict:
    return dict(spec.parameters)


def test_the_graph_runs_on_another_assembly_from_its_file_alone() -> None:
    """`mrr bringup --assembly`: a new arm is one YAML file; the graph follows it."""
    from mrr_arm_controller.arm_controller import wrist_motor_nodes

    specs = {s.executable: s for s in with_assembly(load_graph(GRAPH), "thesis_arm_no_wrist")}
    for executable in ("sim", "arm_controller", "robot_description"):
        assert _params(specs[executable])["assembly"] == "thesis_arm_no_wrist", executable
    assert "modules" not in _params(specs["arm_controller"])
    # the arm controller hosts the wrist node for the DAUJ arm only
    assert wrist_motor_nodes("thesis_arm_no_wrist", "/mrr") == []
    assert wrist_motor_nodes("thesis_arm", "/mrr") == ["/mrr/wrist_m1", "/mrr/wrist_m3"]


def test_an_unknown_assembly_is_refused_with_the_known_ones() -> None:
    with pytest.raises(GraphConfigError, match="thesis_arm_no_wrist"):
        with_assembly(load_graph(GRAPH), "no_such_arm")


def test_params_files_resolve_in_their_own_package(tmp_path: Path) -> None:
    graph = tmp_path / "g.yaml"
    graph.write_text(
        "processes:\n  - {package: mrr_wrist, executable: wrist,"
        " params_files: ['$(find-pkg-share mrr_wrist)/config/wrist.yaml']}\n"
        "  - {package: mrr_wrist, executable: wrist, name: w2,"
        " params_files: ['$(find-pkg-share no_such_package)/config/wrist.yaml']}\n"
    )
    with pytest.raises(GraphConfigError, match="no_such_package"):
        load_graph(graph)
    graph.write_text(graph.read_text().split("  - {package: mrr_wrist, executable: wrist, name")[0])
    (spec,) = load_graph(graph)
    assert spec.params_files[0].name == "wrist.yaml" and spec.params_files[0].is_file()


def test_a_failing_stop_still_leaves_no_process_of_the_graph(monkeypatch, tmp_path) -> None:
    """Whatever fails while the graph stops, none of its processes outlives Graph.stop (an
    interrupted test once leaked a whole graph that then loaded the host for 50 minutes)."""
    import subprocess as sp

    from mrr_bringup import bringup

    popen = sp.Popen(["sleep", "60"], start_new_session=True)

    class _Spec:
        name = "sleeper"
        executable = "sleep"

    class _Reader:
        def join(self, timeout=None) -> None:
            del timeout

    graph = bringup.Graph([], log_dir=tmp_path)
    graph._running.append(bringup._Running(_Spec(), popen, _Reader()))  # type: ignore[arg-type]

    def broken(*args, **kwargs):
        raise RuntimeError("stop failed")

    monkeypatch.setattr(bringup, "stop_process_groups", broken)
    with pytest.raises(RuntimeError, match="stop failed"):
        graph.stop()
    assert popen.poll() is not None  # killed
