"""``mrr snapshot [-o FILE]``: a PNG of the simulated scene (PyBullet's CPU renderer).

If the ``sim`` node is running, it renders its current state (service ``/sim/snapshot``);
otherwise a fresh world is built and rendered at its initial placement (App. B), unless
``--live`` demands the running sim.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from mrr_bringup.exceptions import MrrError


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``snapshot`` command."""
    parser = subparsers.add_parser(
        "snapshot",
        help="render the simulated arm, cart and door to a PNG",
        description="Render the sim's scene with PyBullet's TinyRenderer and write a PNG. Uses "
        "the running sim node when there is one, else renders a fresh world.",
    )
    parser.add_argument("-o", "--output", type=Path, default=Path("snapshot.png"), help="PNG file")
    parser.add_argument("--width", type=int, default=960, help="pixels (16..4096)")
    parser.add_argument("--height", type=int, default=720, help="pixels (16..4096)")
    parser.add_argument("--live", action="store_true", help="fail unless the sim node is running")
    parser.add_argument(
        "--offline", action="store_true", help="do not ask a running sim; render a fresh world"
    )
    parser.add_argument(
        "--assembly", default="thesis_arm", help="assembly of the fresh world (offline)"
    )
    parser.add_argument(
        "--timeout", type=float, default=2.0, help="wait for the sim's service, s (default 2)"
    )
    parser.set_defaults(func=_snapshot)


def _from_running_sim(path: Path, width: int, height: int, timeout: float) -> str | None:
    """Ask the running sim to write the PNG; None when no sim answers within ``timeout``."""
    try:
        import rclpy

        from mrr_msgs.srv import Snapshot
    except ImportError:
        return None
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node("mrr_snapshot", context=context)
    try:
        client = node.create_client(Snapshot, "/sim/snapshot")
        if not client.wait_for_service(timeout_sec=timeout):
            return None
        request = Snapshot.Request(path=str(path), width=width, height=height)
        future = client.call_async(request)
        executor = rclpy.executors.SingleThreadedExecutor(context=context)
        executor.add_node(node)
        executor.spin_until_future_complete(future, timeout_sec=max(timeout, 10.0))
        if not future.done() or future.result() is None:
            raise MrrError("the sim did not answer /sim/snapshot in time")
        response = future.result()
        if not response.success:
            raise MrrError(f"the sim refused: {response.message}")
        return response.message
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def _fresh_world(path: Path, width: int, height: int, assembly: str) -> str:
    try:
        from mrr_sim.sim_errors import SimError
        from mrr_sim.world import World, WorldParams, png_bytes
    except ImportError as exc:
        raise MrrError(f"mrr_sim is not importable ({exc}); build the workspace") from exc
    try:
        world = World(WorldParams(assembly=assembly))
    except SimError as exc:
        raise MrrError(str(exc)) from exc
    try:
        image = world.render(width, height)
    finally:
        world.close()
    try:
        path.write_bytes(png_bytes(image))
    except OSError as exc:
        raise MrrError(f"cannot write {path}: {exc.strerror}") from exc
    return (
        f"no sim running: rendered a fresh '{assembly}' world; wrote {width}x{height} PNG to {path}"
    )


def _snapshot(args: argparse.Namespace) -> int:
    if not (16 <= args.width <= 4096 and 16 <= args.height <= 4096):
        raise MrrError("--width and --height must be 16..4096")
    if args.live and args.offline:
        raise MrrError("--live and --offline exclude each other")
    path = args.output.resolve()
    if not path.parent.is_dir():
        raise MrrError(f"directory {path.parent} does not exist")
    message = None
    if not args.offline:
        message = _from_running_sim(path, args.width, args.height, args.timeout)
        if message is None and args.live:
            raise MrrError(f"no sim node answered /sim/snapshot within {args.timeout:g} s")
    if message is None:
        message = _fresh_world(path, args.width, args.height, args.assembly)
    print(message)
    return 0
