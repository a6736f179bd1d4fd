"""A video of a run from its bag: PyBullet's offscreen renderer replaying what was recorded.

The world of the sim (:class:`mrr_sim.world.World`: the arm of the bag's robot description on
its cart, the door, the ground) is put, frame by frame, in the recorded state: the joints from
``/joint_states``, the cart from ``/sim/cart_pose``, the door from ``/sim/door``; nothing is
simulated. A frame is drawn every 1/``fps`` s of the bag's log time, so the video runs at real
speed and lasts as long as the bag. Each frame shows the time, the task's stage
(``/mrr/supervisor/stage``) and the door angle. Rendering is PyBullet's CPU renderer
(TinyRenderer, no display needed); the MP4 (H.264) is encoded by ``imageio-ffmpeg``, whose
wheel ships ffmpeg.

The door's geometry is not in the bag: its knob radius and width come from the demo's
``details.json`` beside the bag when there is one, else the sim's defaults.
"""

from __future__ import annotations

import bisect
import json
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mrr_bringup.exceptions import MrrError

DEFAULT_FPS = 10.0
DEFAULT_SIZE = (480, 360)


class VideoError(MrrError):
    """No video can be made from this bag; the message says why."""


@dataclass
class Replay:
    """What a video needs from a bag; times in s from the bag's first message."""

    urdf: str = ""
    duration_s: float = 0.0
    joint_t: list[float] = field(default_factory=list)
    joints: list[dict[str, float]] = field(default_factory=list)
    cart_t: list[float] = field(default_factory=list)
    cart: list[tuple[float, float, float]] = field(default_factory=list)  # x, y, yaw
    door_t: list[float] = field(default_factory=list)
    door: list[float] = field(default_factory=list)  # rad
    stage_t: list[float] = field(default_factory=list)
    stage: list[str] = field(default_factory=list)

    @staticmethod
    def at(times: list[float], values: list, t: float, default=None):
        """The last value at or before ``t`` (the first one before it starts)."""
        if not times:
            return default
        i = bisect.bisect_right(times, t) - 1
        return values[max(i, 0)] if i >= 0 or default is None else default


def load_replay(bag: Path) -> Replay:
    """Read a bag's joint states, cart pose, door angle, stage and robot description.

    Raises:
        BagError: not a bag, or not finalised.
        VideoError: no robot description or no joint states in it.
    """
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    from mrr_bringup.report import readable_files

    files = readable_files(Path(bag))
    replay = Replay()
    spans = []
    for f in files:
        with f.open("rb") as stream:
            stats = make_reader(stream).get_summary().statistics
            spans.append((stats.message_start_time, stats.message_end_time))
    t0 = min(s for s, _ in spans)
    replay.duration_s = (max(e for _, e in spans) - t0) * 1e-9
    topics = ["/robot_description", "/joint_states", "/sim/cart_pose", "/sim/door"]
    topics.append("/mrr/supervisor/stage")
    for f in files:
        with f.open("rb") as stream:
            reader = make_reader(stream, decoder_factories=[DecoderFactory()])
            for _s, channel, message, msg in reader.iter_decoded_messages(topics=topics):
                t = (message.log_time - t0) * 1e-9
                topic = channel.topic
                if topic == "/joint_states":
                    if len(msg.name) == len(msg.position):
                        replay.joint_t.append(t)
                        replay.joints.append(dict(zip(msg.name, msg.position, strict=True)))
                elif topic == "/sim/cart_pose":
                    p, o = msg.pose.position, msg.pose.orientation
                    yaw = math.atan2(2 * (o.w * o.z + o.x * o.y), 1 - 2 * (o.y**2 + o.z**2))
                    replay.cart_t.append(t)
                    replay.cart.append((p.x, p.y, yaw))
                elif topic == "/sim/door":
                    replay.door_t.append(t)
                    replay.door.append(msg.angle)
                elif topic == "/mrr/supervisor/stage":
                    replay.stage_t.append(t)
                    replay.stage.append(msg.data)
                elif not replay.urdf:
                    replay.urdf = msg.data
    if not replay.urdf:
        raise VideoError("no /robot_description in the bag: the arm to draw is unknown")
    if not replay.joint_t:
        raise VideoError("no /joint_states in the bag: nothing to replay")
    return replay


def door_geometry(bag: Path) -> dict[str, float]:
    """Knob radius and door width of the run (``details.json`` beside the bag, if any), m."""
    bag = Path(bag)
    bag_dir = bag if bag.is_dir() else bag.parent
    details = bag_dir.parent / "details.json"
    try:
        runs = json.loads(details.read_text())["runs"]
    except (OSError, ValueError, KeyError, TypeError):
        return {}
    for run in runs:
        if isinstance(run, dict) and run.get("name") == bag_dir.name and run.get("door_radius_m"):
            r = float(run["door_radius_m"])
            return {"knob_radius": r, "width": max(0.9, r + 0.1)}  # as the demo sets the sim
    return {}


def frame_times(duration_s: float, fps: float) -> np.ndarray:
    """Times of the frames, s: every 1/fps from 0 over the bag's duration."""
    if fps <= 0 or not math.isfinite(fps):
        raise VideoError(f"fps must be positive, not {fps}")
    count = max(1, math.floor(duration_s * fps) + 1)
    return np.arange(count) / fps


def caption(t: float, stage: str, door_angle: float | None) -> str:
    """The text drawn on a frame."""
    door = "-" if door_angle is None else f"{math.degrees(door_angle):5.1f} deg"
    return f"t = {t:5.1f} s   stage: {stage or '-'}   door: {door}"


def _assembly_of(urdf: str) -> str:
    try:
        return ET.fromstring(urdf).get("name", "")
    except ET.ParseError as exc:
        raise VideoError(f"the robot description is not valid XML: {exc}") from exc


def render_video(
    bag: Path,
    out: Path,
    *,
    fps: float = DEFAULT_FPS,
    size: tuple[int, int] = DEFAULT_SIZE,
    gif: Path | None = None,
    gif_every: int = 5,
    gif_scale: float = 0.5,
) -> dict[str, float]:
    """Render the bag's run to ``out`` (MP4), and optionally a small GIF.

    The GIF holds every ``gif_every``-th frame at ``gif_scale`` of the size, played at the
    video's frame rate (``gif_every`` times faster than real).

    Returns:
        ``frames``, ``fps``, ``duration_s`` of the video and ``bag_duration_s``.

    Raises:
        VideoError, BagError: see :func:`load_replay`; the world cannot be built.
    """
    import imageio.v2 as imageio
    import pybullet as pb
    from mrr_sim.door import DoorParams
    from mrr_sim.sim_errors import SimError
    from mrr_sim.world import CartPose, World, WorldParams
    from PIL import Image, ImageDraw

    replay = load_replay(bag)
    assembly = _assembly_of(replay.urdf)
    try:
        world = World(
            WorldParams(
                assembly=assembly,
                door=DoorParams(**door_geometry(bag)),
                joint_friction=False,
                wrist="identity",
            )
        )
    except SimError as exc:
        raise VideoError(f"cannot build the world of '{assembly}': {exc}") from exc
    times = frame_times(replay.duration_s, fps)
    width, height = size
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    writer = imageio.get_writer(
        str(out), fps=fps, codec="libx264", quality=6, macro_block_size=8, pixelformat="yuv420p"
    )
    small: list[np.ndarray] = []
    try:
        for k, t in enumerate(times):
            joints = replay.at(replay.joint_t, replay.joints, t, {})
            for name, q in joints.items():
                plant = world.plants.get(name)
                if plant is not None:
                    pb.resetJointState(world.arm, plant.index, q, 0.0, physicsClientId=world.client)
            cart = replay.at(replay.cart_t, replay.cart, t)
            if cart is not None:
                world.set_cart_pose(CartPose(*cart))
            angle = replay.at(replay.door_t, replay.door, t)
            if angle is not None:
                world.door.reset(angle)
            image = Image.fromarray(world.render(width, height))
            draw = ImageDraw.Draw(image)
            text = caption(float(t), replay.at(replay.stage_t, replay.stage, t, ""), angle)
            draw.rectangle((0, 0, width, 18), fill=(255, 255, 255))
            draw.text((6, 3), text, fill=(0, 0, 0))
            frame = np.asarray(image)
            writer.append_data(frame)
            if gif is not None and k % gif_every == 0:
                w, h = int(width * gif_scale), int(height * gif_scale)
                small.append(np.asarray(image.resize((w, h), Image.Resampling.LANCZOS)))
    finally:
        writer.close()
        world.close()
    if gif is not None and small:
        imageio.mimsave(str(gif), small, duration=1.0 / fps, loop=0)
    return {
        "frames": len(times),
        "fps": fps,
        "duration_s": len(times) / fps,
        "bag_duration_s": replay.duration_s,
    }
