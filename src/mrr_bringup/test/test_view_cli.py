"""`mrr view` and `mrr bringup --view`: options, and a clear error for a port in use."""

from __future__ import annotations

import os
import socket
import subprocess
from pathlib import Path

import pytest
from mrr_bringup.cli import main
from mrr_bringup.commands.view import check_port, view_spec
from mrr_bringup.exceptions import MrrError

ROOT = Path(__file__).resolve().parents[3]


def test_the_view_process_binds_to_localhost_on_the_port_given() -> None:
    spec = view_spec(9001)
    assert (spec.package, spec.executable) == ("mrr_bringup", "view")
    assert dict(spec.parameters) == {"port": 9001, "host": "127.0.0.1"}


def test_a_port_out_of_range_is_refused(capsys) -> None:
    with pytest.raises(MrrError, match=r"--port must be 0\.\.65535"):
        check_port(70000)
    assert main(["view", "--port", "-1"]) == 1
    assert "--port must be 0..65535" in capsys.readouterr().err


def test_a_taken_port_is_reported_in_one_line_and_the_view_exits() -> None:
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        proc = subprocess.run(
            [str(ROOT / "mrr"), "run", "mrr_bringup", "view", "--ros-args", "-p", f"port:={port}"],
            capture_output=True, text=True, timeout=60, check=False,
            env=dict(os.environ, MRR_SKIP_SETUP="1"),
        )  # fmt: skip
    assert proc.returncode == 2
    assert f"cannot serve on 127.0.0.1:{port}" in proc.stdout + proc.stderr
    assert "Traceback" not in proc.stdout + proc.stderr
