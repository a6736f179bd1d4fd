"""How at once a group of joints switched mode, read from a run's bag (no rclpy).

Every module's ``~/state`` carries the mode the host drives it in (``mode``) and the mode its
firmware reports (``firmware_mode``). A stage change of the door task switches several joints;
this module finds each such switch in a bag and measures its spread: the time between the first
and the last of its joints to show the new mode. Transitions closer than ``window`` s to the
previous one of the same group belong to one switch.

``firmware_mode`` is what the module itself does; PASSIVE runs on the firmware's TORQUE, so a
TORQUE <-> PASSIVE switch shows in ``mode`` only. Both are measured.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from mrr_protocol.codec import Mode

#: Transitions within this long of a switch's first one belong to it, s.
SWITCH_WINDOW = 0.05
#: (time s, module, mode) samples of the modules' states
Samples = list[tuple[float, str, int]]
#: Modes no task switches a joint into (a module enters them by itself or by a request).
UNCOMMANDED = frozenset({int(Mode.FAULT), int(Mode.HOMING)})


@dataclass(frozen=True)
class Transition:
    """One module's mode changing: at ``time`` (s, the state's stamp) to ``mode``."""

    time: float
    module: str
    mode: int


@dataclass(frozen=True)
class Switch:
    """Transitions of several modules that belong to one switch."""

    start: float
    spread: float
    modules: tuple[str, ...]


def transitions(
    samples: Iterable[tuple[float, str, int]], ignore: frozenset[int] = UNCOMMANDED
) -> list[Transition]:
    """The changes in ``samples`` of (time, module, mode), in time order per module.

    A module's first sample is no transition, and neither is a change into a mode of
    ``ignore`` (by default FAULT and HOMING: a fault is no switch the task asked for).
    """
    last: dict[str, int] = {}
    out: list[Transition] = []
    for t, module, mode in sorted(samples, key=lambda s: s[0]):
        before = last.get(module)
        last[module] = mode
        if before is not None and before != mode and mode not in ignore:
            out.append(Transition(t, module, mode))
    return out


def group_switches(changes: Sequence[Transition], window: float = SWITCH_WINDOW) -> list[Switch]:
    """Transitions of two or more modules grouped into switches (see the module docstring)."""
    switches: list[Switch] = []
    group: list[Transition] = []

    def close() -> None:
        modules = {c.module for c in group}
        if len(modules) >= 2:
            times = [c.time for c in group]
            switches.append(Switch(min(times), max(times) - min(times), tuple(sorted(modules))))

    for change in sorted(changes, key=lambda c: c.time):
        if group and change.time - group[0].time > window:
            close()
            group = []
        group.append(change)
    if group:
        close()
    return switches


def read_mode_samples(
    bag: Path,
) -> tuple[list[tuple[float, str, int]], list[tuple[float, str, int]]]:
    """(host-mode samples, firmware-mode samples) of every ``/mrr/<module>/state`` in ``bag``."""
    from mrr_bringup.recorder import decoded_messages

    host: Samples = []
    firmware: Samples = []
    for _topic, msg in decoded_messages(bag, schema="mrr_msgs/msg/ModuleState"):
        t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        host.append((t, str(msg.module), int(msg.mode)))
        firmware.append((t, str(msg.module), int(msg.firmware_mode)))
    return host, firmware


def switch_figures(bag: Path, window: float = SWITCH_WINDOW) -> dict[str, float | int | None]:
    """The switch figures of a run for ``summary.json``.

    ``mode_switches``: switches of two or more modules found (host modes);
    ``mode_switch_spread_max_ms`` and ``firmware_switch_spread_max_ms``: the largest spread of
    one switch in the host's and in the firmware's modes, ms (None: no switch found).
    """
    host, firmware = read_mode_samples(bag)
    out: dict[str, float | int | None] = {}
    for key, samples in (("mode", host), ("firmware", firmware)):
        switches = group_switches(transitions(samples), window)
        if key == "mode":
            out["mode_switches"] = len(switches)
        out[f"{key}_switch_spread_max_ms"] = (
            round(1e3 * max(s.spread for s in switches), 3) if switches else None
        )
    return out
