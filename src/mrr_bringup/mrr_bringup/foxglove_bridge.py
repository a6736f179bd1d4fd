"""What the live view sends to Foxglove, computed from the graph's messages. No rclpy.

The view (:mod:`mrr_bringup.view_node`) forwards the graph's ROS topics to a Foxglove WebSocket
server as they are: CDR bytes with their ``ros2msg`` schema text, which Foxglove decodes as it
decodes a rosbag2 MCAP. This module adds what ROS topics do not carry here (no ``tf2_msgs``
wheel):

* the link transforms as ``foxglove.FrameTransforms`` (:func:`frame_transforms`): on
  :data:`TF_TOPIC` the moving ones, on :data:`TF_STATIC_TOPIC` the constant ones (re-sent to
  every client that subscribes, so a late viewer still sees the whole robot);
* the commanded wrench as an arrow at the tool (:func:`wrench_arrow`, ``foxglove.SceneUpdate``);
* the knob force split along and across the pull (:func:`knob_force`), and the modes of every
  module as one table (:class:`ModeTable`, from /diagnostics), as JSON;
* the request and reply of the mode-switch services (:func:`parse_set_mode`).

The same topic names and schemas go into the bags (:mod:`mrr_bringup.bag_frames`), so one
layout (``doc/foxglove_layout.json``) serves both.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field

from foxglove import messages as fm

from mrr_bringup.exceptions import MrrError
from mrr_bringup.frames import Transform

#: Moving link transforms (joint-driven, the cart, the door), foxglove.FrameTransforms.
TF_TOPIC = "/mrr/tf"
#: Constant link transforms (the URDF's fixed joints), foxglove.FrameTransforms, latched.
TF_STATIC_TOPIC = "/mrr/tf_static"
#: The commanded wrench as an arrow at the tool, foxglove.SceneUpdate.
WRENCH_ARROW_TOPIC = "/mrr/view/wrench_arrow"
#: Knob force along and across the pull (JSON).
KNOB_FORCE_TOPIC = "/mrr/view/knob_force"
#: Working mode of every joint module (JSON).
MODES_TOPIC = "/mrr/view/modes"
#: Arrow length per newton of the commanded force, m/N.
ARROW_SCALE = 0.01
#: Mode names a set_mode request may use, and their SetMode codes.
SET_MODES = {"off": 0, "position": 1, "torque": 2, "passive": 3}
PASSIVE_STRATEGIES = ("", "trend", "model", "torque_feedback", "torque_loop")

KNOB_FORCE_SCHEMA = {
    "title": "mrr.KnobForce",
    "type": "object",
    "properties": {
        "timestamp": {"type": "number", "description": "s"},
        "along_pull_n": {"type": "number", "description": "-f_y of tool, N"},
        "internal_n": {"type": "number", "description": "|(f_x, f_z)| of tool, N"},
        "magnitude_n": {"type": "number", "description": "|f|, N"},
        "door_angle_deg": {"type": "number"},
    },
}
MODES_SCHEMA = {
    "title": "mrr.JointModes",
    "type": "object",
    "properties": {
        "modes": {
            "type": "array",
            "items": {
                "type": "object",
                "properties": {
                    "module": {"type": "string"},
                    "mode": {"type": "string"},
                    "fault": {"type": "string"},
                },
            },
        }
    },
}
SET_MODE_REQUEST_SCHEMA = {
    "title": "mrr_msgs/srv/SetMode_Request",
    "type": "object",
    "properties": {
        "mode": {"type": "string", "enum": sorted(SET_MODES, key=SET_MODES.get)},
        "passive_strategy": {"type": "string", "enum": list(PASSIVE_STRATEGIES)},
        "motion_trend": {"type": "integer", "enum": [-1, 0, 1]},
    },
    "required": ["mode"],
}
SET_MODE_RESPONSE_SCHEMA = {
    "title": "mrr_msgs/srv/SetMode_Response",
    "type": "object",
    "properties": {"success": {"type": "boolean"}, "message": {"type": "string"}},
}


class RequestError(MrrError):
    """A service request from a viewer is malformed; the message says what is wrong."""


def stamp(ns: int) -> fm.Timestamp:
    """A Foxglove timestamp from nanoseconds."""
    return fm.Timestamp(int(ns // 1_000_000_000), int(ns % 1_000_000_000))


def frame_transforms(transforms: Iterable[Transform], stamp_ns: int) -> fm.FrameTransforms:
    """``foxglove.FrameTransforms`` of ``transforms``, all stamped ``stamp_ns``."""
    t = stamp(stamp_ns)
    return fm.FrameTransforms(
        transforms=[
            fm.FrameTransform(
                timestamp=t,
                parent_frame_id=tr.parent,
                child_frame_id=tr.child,
                translation=fm.Vector3(
                    x=tr.translation[0], y=tr.translation[1], z=tr.translation[2]
                ),
                rotation=fm.Quaternion(
                    x=tr.rotation[0], y=tr.rotation[1], z=tr.rotation[2], w=tr.rotation[3]
                ),
            )
            for tr in transforms
        ]
    )


def rotation_from_x(direction: Sequence[float]) -> tuple[float, float, float, float]:
    """Quaternion (x, y, z, w) turning +x onto ``direction`` (any length > 0).

    Raises:
        ValueError: ``direction`` is zero or not finite.
    """
    dx, dy, dz = (float(v) for v in direction)
    norm = math.sqrt(dx * dx + dy * dy + dz * dz)
    if not math.isfinite(norm) or norm < 1e-12:
        raise ValueError(f"direction {tuple(direction)} has no length")
    dx, dy, dz = dx / norm, dy / norm, dz / norm
    if dx < -1.0 + 1e-9:  # opposite to +x: half a turn about z
        return (0.0, 0.0, 1.0, 0.0)
    # half-way quaternion: axis x cross d, angle acos(x . d)
    w = 1.0 + dx
    x, y, z = 0.0, -dz, dy
    n = math.sqrt(w * w + x * x + y * y + z * z)
    return (x / n, y / n, z / n, w / n)


def wrench_arrow(
    force: Sequence[float], frame_id: str, stamp_ns: int, scale: float = ARROW_SCALE
) -> fm.SceneUpdate:
    """The commanded force as an arrow from the origin of ``frame_id`` (the tool).

    Its length is ``scale`` m per N; a zero force deletes nothing and draws no arrow.
    """
    magnitude = math.sqrt(sum(float(v) ** 2 for v in force))
    arrows = []
    if magnitude > 1e-6 and math.isfinite(magnitude):
        x, y, z, w = rotation_from_x(force)
        length = magnitude * scale
        arrows.append(
            fm.ArrowPrimitive(
                pose=fm.Pose(
                    position=fm.Vector3(x=0.0, y=0.0, z=0.0),
                    orientation=fm.Quaternion(x=x, y=y, z=z, w=w),
                ),
                shaft_length=0.8 * length,
                shaft_diameter=0.01,
                head_length=0.2 * length,
                head_diameter=0.025,
                color=fm.Color(r=0.85, g=0.15, b=0.15, a=1.0),
            )
        )
    return fm.SceneUpdate(
        entities=[
            fm.SceneEntity(
                timestamp=stamp(stamp_ns),
                frame_id=frame_id,
                id="wrench_command",
                frame_locked=True,
                arrows=arrows,
            )
        ]
    )


def knob_force(
    force: Sequence[float], stamp_s: float, door_angle: float | None = None
) -> dict[str, float]:
    """The knob force (``tool`` frame, N) along the pull (-y of tool) and across it."""
    fx, fy, fz = (float(v) for v in force)
    out = {
        "timestamp": float(stamp_s),
        "along_pull_n": -fy,
        "internal_n": math.hypot(fx, fz),
        "magnitude_n": math.sqrt(fx * fx + fy * fy + fz * fz),
    }
    if door_angle is not None:
        out["door_angle_deg"] = math.degrees(door_angle)
    return out


#: A module's status name in /diagnostics: the joint drivers' "mrr/<module>: joint driver", the
#: wrist node's "/mrr/wrist: DAUJ wrist".
_STATUS_NAME = re.compile(r"^/?mrr/([a-z_0-9]+): ")


@dataclass
class ModeTable:
    """The working mode of every module, for a table panel, from the nodes' /diagnostics.

    The joint drivers and the wrist node report their mode (key ``mode``) at 1 Hz; that keeps
    the view off the modules' 250 Hz states (the table lags a mode switch by up to 1 s).
    """

    modules: list[str] = field(default_factory=list)
    _modes: dict[str, tuple[str, str]] = field(default_factory=dict)

    def add(self, module: str) -> None:
        """Give ``module`` a row (``-`` until its mode is known)."""
        if module not in self.modules:
            self.modules.append(module)

    def update(self, module: str, mode: str, fault: str = "") -> bool:
        """Take a module's mode name; True when the table changed."""
        self.add(module)
        value = (str(mode).upper(), str(fault))
        if self._modes.get(module) == value:
            return False
        self._modes[module] = value
        return True

    def take_diagnostics(self, statuses: Iterable[tuple[str, Mapping[str, str]]]) -> bool:
        """Take (status name, key/values) of a DiagnosticArray; True when the table changed."""
        changed = False
        for name, values in statuses:
            match = _STATUS_NAME.match(name)
            if match is None or "mode" not in values:
                continue
            code = values.get("fault_code", "0")
            fault = values.get("fault_message", "") or ("" if code in ("", "0") else f"code {code}")
            changed |= self.update(match.group(1), values["mode"], fault)
        return changed

    def message(self) -> dict[str, list[dict[str, str]]]:
        """The table as JSON: one row per module."""
        rows = []
        for module in self.modules:
            mode, fault = self._modes.get(module, ("-", ""))
            rows.append({"module": module, "mode": mode, "fault": fault})
        return {"modes": rows}


def parse_set_mode(payload: bytes) -> tuple[int, str, int]:
    """A viewer's set_mode request (JSON) as (SetMode mode code, passive strategy, trend).

    Accepts ``{"mode": "passive", "passive_strategy": "model", "motion_trend": 0}``; the mode
    may also be its code (0..3).

    Raises:
        RequestError: not JSON, or an unknown mode, strategy or trend.
    """
    try:
        request = json.loads(payload.decode("utf-8") or "{}")
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise RequestError(f"the request is not JSON: {exc}") from None
    if not isinstance(request, Mapping):
        raise RequestError("the request must be a JSON object with a 'mode'")
    mode = request.get("mode")
    if isinstance(mode, str) and mode.lower() in SET_MODES:
        code = SET_MODES[mode.lower()]
    elif isinstance(mode, int) and not isinstance(mode, bool) and mode in SET_MODES.values():
        code = mode
    else:
        raise RequestError(
            f"unknown mode {mode!r}; use one of {', '.join(sorted(SET_MODES, key=SET_MODES.get))}"
        )
    strategy = request.get("passive_strategy", "")
    if strategy not in PASSIVE_STRATEGIES:
        raise RequestError(
            f"unknown passive_strategy {strategy!r}; use one of {', '.join(PASSIVE_STRATEGIES[1:])}"
        )
    trend = request.get("motion_trend", 0)
    if trend not in (-1, 0, 1) or isinstance(trend, bool):
        raise RequestError(f"motion_trend must be -1, 0 or 1, not {trend!r}")
    return code, strategy, int(trend)


def set_mode_reply(success: bool, message: str) -> bytes:
    """A set_mode reply as the viewer receives it (JSON)."""
    return json.dumps({"success": bool(success), "message": str(message)}).encode("utf-8")


def json_schema_bytes(schema: Mapping) -> bytes:
    """A JSON schema as the bytes a channel or service advertises."""
    return json.dumps(schema).encode("utf-8")
