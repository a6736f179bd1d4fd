"""Workspace-level checks: two real processes talk, `./mrr run` errors, the lint gate."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _mrr(*args: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, MRR_SKIP_SETUP="1")  # make test has set up already
    return subprocess.run(
        [str(ROOT / "mrr"), *args], capture_output=True, text=True, env=env, timeout=60, check=False
    )


@pytest.mark.graph
def test_two_processes_exchange_module_state_and_set_mode(process_group) -> None:
    server = process_group.start("mrr_bringup", "selftest_peer", "server", "--timeout", "30")
    client = process_group.start("mrr_bringup", "selftest_peer", "client", "--timeout", "30")
    deadline = time.monotonic() + 40
    while client.alive() and time.monotonic() < deadline:
        time.sleep(0.1)
    assert client.popen.wait(timeout=5) == 0, client.output()
    assert "state from 'selftest'" in client.output()
    assert "set_mode -> mode set to 2" in client.output()
    assert server.popen.wait(timeout=10) == 0, server.output()


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (("run", "no_such_pkg", "x"), "package 'no_such_pkg' not found"),
        (("run", "mrr_sim", "no_such_exe"), "package 'mrr_sim' has no executable 'no_such_exe'"),
    ],
)
def test_mrr_run_unknown_names_fail_with_one_line(args: tuple[str, ...], expected: str) -> None:
    result = _mrr(*args)
    assert result.returncode != 0
    assert "Traceback" not in result.stderr + result.stdout
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert expected in lines[0]
    assert "available" in lines[0]


def test_mrr_run_starts_a_real_executable() -> None:
    result = _mrr("run", "mrr_bringup", "selftest_peer", "--help")
    assert result.returncode == 0, result.stderr
    assert "usage: selftest_peer" in result.stdout


def test_mrr_help_lists_commands() -> None:
    result = _mrr("--help")
    assert result.returncode == 0
    for command in ("run", "exec", "selftest"):
        assert command in result.stdout


def test_mrr_exec_runs_inside_the_environment() -> None:
    code = "import os, mrr_msgs.msg; print(os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'])"
    result = _mrr("exec", "--", "python", "-c", code)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "LOCALHOST"


def test_lint_gate_rejects_badly_formatted_code(tmp_path: Path) -> None:
    bad = tmp_path / "bad_format.py"
    bad.write_text('"""A module."""\n\n\ndef f( x ):\n  return x+1\n')
    result = subprocess.run(
        [str(ROOT / "tools" / "lint.sh"), str(bad)], capture_output=True, text=True, check=False
    )
    assert result.returncode != 0
    assert "would be reformatted" in result.stdout
    assert "lint: failed" in result.stderr


def test_lint_gate_accepts_well_formatted_code(tmp_path: Path) -> None:
    good = tmp_path / "good_format.py"
    good.write_text(
        '"""A module."""\n\n\ndef f(x: int) -> int:\n    """Add one."""\n    return x + 1\n'
    )
    result = subprocess.run(
        [str(ROOT / "tools" / "lint.sh"), str(good)], capture_output=True, text=True, check=False
    )
    assert result.returncode == 0, result.stdout + result.stderr


def test_setup_names_missing_build_tools(tmp_path: Path) -> None:
    # A PATH holding only python3.11: setup must say which tools are missing, without a traceback.
    bindir = tmp_path / "bin"
    bindir.mkdir()
    (bindir / "python3.11").symlink_to(sys.executable)
    env = {"PATH": str(bindir), "HOME": str(tmp_path)}
    result = subprocess.run(
        [str(bindir / "python3.11"), str(ROOT / "tools" / "setup_env.py")],
        capture_output=True,
        text=True,
        env=env,
        timeout=60,
        check=False,
    )
    assert result.returncode == 1
    assert "Traceback" not in result.stderr
    assert "missing build tools: cmake, gcc, g++, make" in result.stderr


def test_setup_is_a_no_op_when_up_to_date() -> None:
    result = subprocess.run(
        ["python3.11", str(ROOT / "tools" / "setup_env.py")],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert result.returncode == 0, result.stderr
    assert "building" not in result.stdout and "installing" not in result.stdout
