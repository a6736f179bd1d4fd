"""`mrr mode`: switching a real driver's working mode from the command line."""

from __future__ import annotations

import os
import random
import subprocess
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _mrr(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [str(ROOT / "mrr"), *args],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
        env=dict(os.environ, MRR_SKIP_SETUP="1"),
    )


@pytest.mark.graph
def test_mode_switches_through_the_driver_service(process_group) -> None:
    port = str(21000 + (os.getpid() * 31 + random.randrange(5000)) % 20000)
    process_group.start("mrr_sim", "module_sim", "--port", port, "--module", "shoulder:2:large")
    process_group.start(
        "mrr_joint_driver", "joint_driver", "--ros-args", "-r", "__ns:=/mrr",
        "-r", "__node:=shoulder", "-p", f"can.port:={port}", "-p", "control_rate:=50.0",
        "-p", "module_timeout:=0.5", "-p", "module_watchdog_timeout:=0.5",
        name="driver_shoulder",
    )  # fmt: skip
    deadline = time.monotonic() + 40
    result = _mrr("mode", "shoulder", "position", "--timeout", "5")
    while result.returncode != 0 and time.monotonic() < deadline:
        time.sleep(0.5)  # the driver is still connecting, or start-up load latched a fault
        if "clear_fault first" in result.stderr:
            cleared = _mrr("clear-fault", "shoulder")
            assert cleared.returncode == 0, cleared.stderr
        result = _mrr("mode", "shoulder", "position", "--timeout", "5")
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith("shoulder: ")
    passive = _mrr("mode", "shoulder", "passive", "--strategy", "model")
    assert passive.returncode == 0, passive.stderr
    back = _mrr("mode", "shoulder", "position")
    assert back.returncode == 0, back.stderr
    brake = _mrr("brake", "shoulder", "on")
    assert "shoulder: " in brake.stdout + brake.stderr


def test_mode_refuses_unknown_modes_and_missing_nodes() -> None:
    bad = _mrr("mode", "shoulder", "flying")
    assert bad.returncode == 2
    assert "invalid choice: 'flying'" in bad.stderr
    missing = _mrr("mode", "no_such_module", "position", "--timeout", "0.5")
    assert missing.returncode == 1
    assert "module 'no_such_module' offers no /mrr/no_such_module/set_mode" in missing.stderr
    assert "running modules: none" in missing.stderr
    assert "Traceback" not in bad.stderr + missing.stderr
