"""``mrr selftest``: check that two processes can talk over DDS with the MRR interfaces."""

from __future__ import annotations

import argparse
import subprocess

from mrr_ros_common.ament_run import resolve_executable

from mrr_bringup.exceptions import MrrError


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``selftest`` command."""
    parser = subparsers.add_parser(
        "selftest",
        help="start two processes that exchange a ModuleState and a SetMode call",
    )
    parser.add_argument("--timeout", type=float, default=20.0, help="seconds before giving up")
    parser.set_defaults(func=_selftest)


def _selftest(args: argparse.Namespace) -> int:
    exe = resolve_executable("mrr_bringup", "selftest_peer")
    timeout = str(args.timeout)
    server = subprocess.Popen([exe, "server", "--timeout", timeout])
    try:
        client = subprocess.run(
            [exe, "client", "--timeout", timeout], check=False, timeout=args.timeout + 10
        )
        server_rc = server.wait(timeout=args.timeout + 10)
    except subprocess.TimeoutExpired as exc:
        raise MrrError("self-test peers did not finish in time") from exc
    finally:
        if server.poll() is None:
            server.kill()
            server.wait()
    if client.returncode != 0 or server_rc != 0:
        raise MrrError(
            f"self-test failed (client exit {client.returncode}, server exit {server_rc})"
        )
    print("selftest: topic and service between two processes OK")
    return 0
