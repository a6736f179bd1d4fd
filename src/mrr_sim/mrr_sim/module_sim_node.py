"""``module_sim``: serve any number of emulated joint modules on any python-can bus.

A plain python-can process (no rclpy needed: the modules only talk CAN). It runs each module's
firmware (:mod:`mrr_sim.module_firmware`) at 1 kHz against the standalone 1-DoF plant
(:mod:`mrr_sim.joint_plant`) with the module class's truth friction
(:mod:`mrr_sim.joint_friction`), answers host frames as soon as they arrive, and sends every
frame through the DBC codec. Check a driver configuration against ``vcan0`` before touching
hardware::

    ros2 run mrr_sim module_sim --interface socketcan --channel vcan0 --arm
    ./mrr run mrr_sim module_sim --module elbow:3:mrr2 --module waist:1:large

On this project's machines use ``--interface udp_multicast --channel 239.74.163.2`` (the default;
hop limit is forced to 0 so no frame leaves the host).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import sys
import time
from dataclasses import dataclass
from typing import Any

import can
import numpy as np
from mrr_model.modules import module_class, module_classes, module_table
from mrr_protocol.can_io import FrameReader, RawFrame
from mrr_ros_common.control_process import freeze_startup, set_switch_interval
from mrr_ros_common.realtime import SWITCH_INTERVAL, make_realtime

from mrr_sim.joint_friction import JointFriction, module_friction
from mrr_sim.joint_plant import JointPlant
from mrr_sim.module_firmware import ModuleFirmware, firmware_config

#: SCHED_FIFO priority of the serve loop by default: the firmware it stands in for is real-time.
#: Above the standalone drivers' (60, config/arm_modules.yaml) and the demo graph's supervisor
#: (58): at normal priority, a process of higher priority on this 2-core host held the serve
#: loop off long enough for the driver to declare its module lost.
DEFAULT_REALTIME_PRIORITY = 70


@dataclass
class EmulatedModule:
    """One module: firmware + plant."""

    name: str
    firmware: ModuleFirmware
    plant: JointPlant


def build_module(
    name: str, node_id: int, module_type: str, seed: int, overrides: dict[str, float] | None = None
) -> EmulatedModule:
    """Firmware and plant of one module; limits from ``mrr_model.modules`` when known."""
    spec = module_table().get(name)
    settings: dict[str, float] = {}
    if spec is not None:
        settings = {
            "position_min": spec.position_min,
            "position_max": spec.position_max,
            "limit_switch_min": spec.position_min - math.radians(2.0),
            "limit_switch_max": spec.position_max + math.radians(2.0),
            "home_switch_position": 0.5 * (spec.position_min + spec.position_max),
            "home_position": 0.5 * (spec.position_min + spec.position_max),
        }
    settings.update(overrides or {})
    config = firmware_config(module_type, node_id, **settings)
    rng = np.random.default_rng(seed)
    facts = module_class(module_type)
    motor, link = facts.rotor_inertia, facts.bench_load_inertia
    start = min(max(0.0, config.position_min), config.position_max)
    plant = JointPlant(
        motor,
        link,
        JointFriction(module_friction(module_type), rng=rng),
        position=start,
        hard_stop_min=config.limit_switch_min - 2 * config.hard_limit_overtravel,
        hard_stop_max=config.limit_switch_max + 2 * config.hard_limit_overtravel,
    )
    return EmulatedModule(name, ModuleFirmware(config, rng), plant)


def parse_module(text: str) -> tuple[str, int, str]:
    """``name:node_id[:type]`` -> (name, node id, module type)."""
    parts = text.split(":")
    if len(parts) not in (2, 3):
        raise argparse.ArgumentTypeError(f"'{text}': expected name:node_id[:large|mrr2]")
    name = parts[0]
    try:
        node_id = int(parts[1])
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"'{text}': node id '{parts[1]}' is not a number"
        ) from None
    table = module_table()
    default_type = table[name].module_type if name in table else "mrr2"
    module_type = parts[2] if len(parts) == 3 else default_type
    if module_type not in module_classes():
        raise argparse.ArgumentTypeError(f"'{text}': module type must be large or mrr2")
    return name, node_id, module_type


class ModuleSimulator:
    """The serve loop: frames in -> firmware -> frames out; firmware + plants at 1 kHz."""

    def __init__(
        self, bus: can.BusABC, modules: list[EmulatedModule], rate: float = 1000.0
    ) -> None:
        self.bus = bus
        self.modules = {m.firmware.node_id: m for m in modules}
        if len(self.modules) != len(modules):
            raise ValueError("two modules share a node id")
        self.period = 1.0 / rate
        self.running = True
        self.overruns = 0
        self.ticks = 0
        self.send_errors = 0
        self.rx_frames = 0
        self.undecodable = 0

    def _flush(self, module: EmulatedModule) -> None:
        for arbitration_id, data in module.firmware.drain():
            try:
                self.bus.send(
                    can.Message(arbitration_id=arbitration_id, data=data, is_extended_id=False),
                    timeout=0.01,
                )
            except (can.CanError, OSError) as exc:
                self.send_errors += 1
                if self.send_errors in (1, 10, 100) or self.send_errors % 1000 == 0:
                    print(f"module_sim: send failed ({self.send_errors}x): {exc}", file=sys.stderr)

    def _dispatch(self, message: RawFrame, now: float) -> None:
        self.rx_frames += 1
        if message.is_error_frame or message.is_extended_id:
            return
        module = self.modules.get(message.arbitration_id & 0x7F)
        if module is None:
            return
        module.firmware.receive(message.arbitration_id, bytes(message.data), now)
        self._flush(module)

    def tick(self, now: float) -> None:
        """One firmware cycle of every module."""
        for module in self.modules.values():
            actuation = module.firmware.control(now, module.plant.measure())
            module.plant.apply(actuation.motor_torque, actuation.brake_engaged)
            module.plant.step(self.period)
            self._flush(module)
        self.ticks += 1

    def run(self, duration: float = math.inf) -> None:
        """Serve until stopped (signal) or ``duration`` s have passed.

        Each firmware tick first reads every frame queued since the last one (the firmware's
        command interpreter runs at its tick rate, as on the DSP), then steps every module.
        Sleeping between ticks rather than waking for each frame keeps the cost per frame
        low: on udp_multicast this process receives every frame of the bus, its own included.
        """
        reader = FrameReader(self.bus)
        start = time.monotonic()
        next_tick = start
        try:
            while self.running and time.monotonic() - start < duration:
                now = time.monotonic()
                wait = next_tick - now
                if wait > 0.0:
                    time.sleep(wait)
                    continue
                try:
                    frames = reader.read()
                except (can.CanError, OSError, ValueError) as exc:
                    print(f"module_sim: receive failed: {exc}", file=sys.stderr)
                    frames = []
                received = time.monotonic()
                for frame in frames:
                    self._dispatch(frame, received)
                self.tick(now)
                next_tick += self.period
                if now - next_tick > 20 * self.period:  # far behind (machine busy): resync
                    self.overruns += 1
                    next_tick = now + self.period
        finally:
            self.undecodable += reader.undecodable
            reader.close()


def _build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="module_sim", description="Emulated MRR joint modules on a python-can bus."
    )
    parser.add_argument("--interface", default="udp_multicast", help="python-can interface")
    parser.add_argument("--channel", default="239.74.163.2", help="python-can channel")
    parser.add_argument("--port", type=int, default=None, help="udp_multicast port")
    parser.add_argument("--bitrate", type=int, default=1_000_000, help="bit/s (real buses)")
    parser.add_argument(
        "--extra-args", default="{}", help="extra can.Bus keyword arguments (JSON object)"
    )
    parser.add_argument(
        "--module",
        action="append",
        type=parse_module,
        default=[],
        help="name:node_id[:large|mrr2]; repeat for more modules",
    )
    parser.add_argument("--arm", action="store_true", help="the six modules of the arm")
    parser.add_argument("--rate", type=float, default=1000.0, help="firmware rate, Hz")
    parser.add_argument("--seed", type=int, default=1, help="seed of noise and friction scatter")
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="firmware config override for every module, e.g. watchdog_timeout=0.05",
    )
    parser.add_argument(
        "--corrupt-probability", type=float, default=0.0, help="fault injection: corrupt frames"
    )
    parser.add_argument(
        "--nice",
        type=int,
        default=0,
        help="niceness increment; negative (root) favours the emulator, which stands in for "
        "real-time firmware, on a loaded machine",
    )
    parser.add_argument(
        "--realtime-priority",
        type=int,
        default=DEFAULT_REALTIME_PRIORITY,
        metavar="0..99",
        help="SCHED_FIFO priority of the serve loop (0: normal scheduling; refused without "
        "root or CAP_SYS_NICE, it runs at normal priority with a warning); the firmware it "
        f"stands in for is real-time, so it is above the drivers' (default "
        f"{DEFAULT_REALTIME_PRIORITY})",
    )
    parser.add_argument("--duration", type=float, default=math.inf, help="stop after s")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point ``module_sim``."""
    args = _build_parser().parse_args(argv)
    modules_wanted = list(args.module)
    if args.arm:
        modules_wanted += [(s.name, s.node_id, s.module_type) for s in module_table().values()]
    if not modules_wanted:
        print("module_sim: no modules; use --arm or --module name:node_id[:type]", file=sys.stderr)
        return 2
    overrides: dict[str, float] = {}
    for item in args.set:
        key, _, value = item.partition("=")
        try:
            overrides[key] = float(value)
        except ValueError:
            print(f"module_sim: --set {item}: value must be a number", file=sys.stderr)
            return 2
    try:
        extra: dict[str, Any] = json.loads(args.extra_args)
    except json.JSONDecodeError as exc:
        print(f"module_sim: --extra-args is not JSON: {exc}", file=sys.stderr)
        return 2
    bus_kwargs: dict[str, Any] = {"interface": args.interface, "channel": args.channel, **extra}
    if args.interface == "udp_multicast":
        bus_kwargs["hop_limit"] = 0  # never let a frame leave this host
        if args.port is not None:
            bus_kwargs["port"] = args.port
    elif args.interface != "virtual":
        bus_kwargs["bitrate"] = args.bitrate
    try:
        modules = [
            build_module(name, node_id, module_type, args.seed + node_id, overrides)
            for name, node_id, module_type in modules_wanted
        ]
    except (TypeError, KeyError, ValueError) as exc:
        print(f"module_sim: bad module configuration: {exc}", file=sys.stderr)
        return 2
    for module in modules:
        module.firmware.injection.corrupt_probability = args.corrupt_probability
    if args.nice:
        try:
            os.nice(args.nice)
        except OSError as exc:
            print(f"module_sim: cannot change niceness by {args.nice}: {exc}", file=sys.stderr)
    problem = make_realtime(args.realtime_priority)
    if problem is not None:
        print(f"module_sim: {problem}", file=sys.stderr)
    set_switch_interval(SWITCH_INTERVAL)
    try:
        bus = can.Bus(**bus_kwargs)
    except (can.CanError, OSError, ValueError) as exc:
        print(f"module_sim: cannot open bus {bus_kwargs}: {exc}", file=sys.stderr)
        return 1
    try:
        simulator = ModuleSimulator(bus, modules, args.rate)
        # What is built so far lives as long as the process: keep it out of the cyclic
        # collector, whose full passes over it took ~14 ms (3.5 cycles at 250 Hz).
        freeze_startup()
    except ValueError as exc:
        print(f"module_sim: {exc}", file=sys.stderr)
        bus.shutdown()
        return 2

    def stop(signum: int, frame: object) -> None:
        del signum, frame
        simulator.running = False

    signal.signal(signal.SIGINT, stop)
    signal.signal(signal.SIGTERM, stop)
    names = ", ".join(f"{m.name}={m.firmware.node_id}" for m in modules)
    print(f"module_sim: serving {names} on {bus_kwargs} at {args.rate:g} Hz", flush=True)
    try:
        simulator.run(args.duration)
    finally:
        bus.shutdown()
        print(
            f"module_sim: stopped after {simulator.ticks} ticks, {simulator.overruns} overruns, "
            f"{simulator.rx_frames} frames received",
            flush=True,
        )
        for module in modules:
            # the firmware's sensor-to-actuation age (PROTOCOL.md, COMMAND.state_reference)
            figures = module.firmware.latency_figures()
            print(
                f"module_sim: {module.name} sensor-to-actuation age p50/p99/max "
                f"{figures['sensor_to_actuation_p50_ms']:.3f}/"
                f"{figures['sensor_to_actuation_p99_ms']:.3f}/"
                f"{figures['sensor_to_actuation_max_ms']:.3f} ms over the last "
                f"{figures['sensor_to_actuation_samples']:.0f} COMMANDs",
                flush=True,
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
