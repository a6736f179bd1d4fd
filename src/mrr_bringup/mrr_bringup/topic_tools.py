"""What ``mrr echo`` and ``mrr topics`` need besides rclpy: types, QoS choice, rates, printing.

Pure: message classes are imported by name and read through their generated introspection
(``get_fields_and_field_types``); publishers' QoS profiles are passed in; no node, no graph.
"""

from __future__ import annotations

import importlib
import math
from collections import deque
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import yaml

from mrr_bringup.exceptions import MrrError


class UnknownType(MrrError):
    """A message type name that does not import."""


def import_type(type_name: str) -> Any:
    """The message class of ``pkg/msg/Name`` (or ``pkg/Name``), as ``ros2 topic echo`` finds it.

    Raises:
        UnknownType: malformed name, or the package is not installed/built.
    """
    parts = type_name.split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3 or not all(parts):
        raise UnknownType(f"'{type_name}' is not a message type name (pkg/msg/Name)")
    package, kind, name = parts
    try:
        module = importlib.import_module(f"{package}.{kind}")
        return getattr(module, name)
    except (ImportError, AttributeError) as exc:
        raise UnknownType(f"message type '{type_name}' is not available here ({exc})") from exc


def to_plain(value: Any) -> Any:
    """A message (or field value) as plain Python data: dicts, lists, numbers, strings."""
    fields = getattr(value, "get_fields_and_field_types", None)
    if callable(fields):
        return {name: to_plain(getattr(value, name)) for name in fields()}
    if isinstance(value, (bytes, bytearray)):
        return list(value)
    if isinstance(value, (list, tuple)) or type(value).__name__ in ("ndarray", "array"):
        return [to_plain(v) for v in value]
    if hasattr(value, "item") and not isinstance(value, (int, float, str, bool)):
        return value.item()  # numpy scalars
    return value


def message_yaml(msg: Any) -> str:
    """One message as YAML, in the field order of its definition, ending with ``---``."""
    text = yaml.safe_dump(to_plain(msg), sort_keys=False, default_flow_style=None, width=100)
    return text + "---"


@dataclass(frozen=True)
class QosChoice:
    """The QoS a subscriber takes to hear every publisher of a topic (and a latched sample)."""

    reliable: bool
    transient_local: bool


def subscription_qos(publishers: Iterable[tuple[bool, bool]]) -> QosChoice:
    """The subscription QoS for publishers given as (reliable, transient_local) pairs.

    A best-effort, volatile subscriber matches every publisher; it is the choice unless every
    publisher is reliable and transient-local (a latched topic such as /robot_description),
    where a reliable transient-local subscriber also gets the sample published before it came.
    """
    pubs = list(publishers)
    latched = bool(pubs) and all(rel and tl for rel, tl in pubs)
    return QosChoice(reliable=latched, transient_local=latched)


class RateEstimator:
    """Message rate over the last ``window`` s of arrival times, like ``ros2 topic hz``."""

    def __init__(self, window: float = 2.0) -> None:
        self.window = window
        self._times: deque[float] = deque()

    def add(self, t: float) -> None:
        """One arrival at time ``t``, s (monotonic)."""
        self._times.append(t)
        while self._times and t - self._times[0] > self.window:
            self._times.popleft()

    def rate(self, now: float | None = None) -> float:
        """Messages per second over the window; 0.0 with fewer than two arrivals.

        ``now`` (s) drops arrivals older than the window first, so a topic that went silent
        falls to 0.
        """
        if now is not None:
            while self._times and now - self._times[0] > self.window:
                self._times.popleft()
        if len(self._times) < 2:
            return 0.0
        span = self._times[-1] - self._times[0]
        return (len(self._times) - 1) / span if span > 0 else math.inf


def format_columns(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """A plain-text table: left-aligned columns two spaces apart, a dashed line under the header."""
    widths = [max([len(h), *(len(r[i]) for r in rows)]) for i, h in enumerate(header)]
    lines = ["  ".join(h.ljust(w) for h, w in zip(header, widths, strict=True)).rstrip()]
    lines.append("  ".join("-" * w for w in widths))
    lines += ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip() for r in rows]
    return "\n".join(lines)


def format_rate(hz: float | None) -> str:
    """A rate for the topics table: ``250.0 Hz``, ``-`` for none heard, ``latched``."""
    if hz is None:
        return "-"
    return f"{hz:.1f} Hz" if math.isfinite(hz) else "burst"
