"""Benchmark: the bus load of the arm's control cycle, classic against lean; prints JSON.

    ./mrr exec -- python src/mrr_protocol/benchmarks/bench_bus_rate.py

For the modules of an assembly (the thesis arm's six by default), per cycle variant:

- ``classic``: COMMAND + STATE + STATUS per module and cycle (PROTOCOL.md, "Bus-time budget");
- ``lean_N``: COMMAND + STATE per cycle, STATUS after every Nth STATE only (PROTOCOL.md, "Lean
  cycle"; the driver's ``status_interval``), so 2 + 1/N frames per module and cycle;

it computes, from the DBC's frame lengths and :mod:`mrr_protocol.bus_timing`:

- the frames and the worst-case bits (every frame stuffed as badly as it can be) per module
  and cycle, and per cycle of the arm;
- the module heartbeats' bits per second (MODULE_HEARTBEAT every ``heartbeat_period`` of the
  emulated firmware's defaults);
- the worst-case bus load at ``--rate`` (250 Hz), heartbeats included, and the highest cycle
  rate whose worst-case load stays within ``--load`` (70 %), with and without heartbeats
  (PROTOCOL.md's table leaves them out).

With ``--simulate`` s > 0 it also runs the arm: one :class:`DriverCore` per module against the
emulated firmware (1 kHz, standalone plants), every frame seen by every driver as on one bus,
holding POSITION at ``--rate`` for that long in each variant, and reports the measured load
(the exact stuffed length of every frame on the bus, heartbeats, configuration and change-
triggered STATUS frames included), the counters that would show a problem (MODULE_LOST,
dropped frames, sequence resyncs, bus conflicts) and the firmware's sensor-to-actuation age.
A change-triggered STATUS (any flag, mode or fault change) comes on top of the lean figures;
while the arm holds, there is none.
"""

from __future__ import annotations

import argparse
import json
import math
from typing import Any

import numpy as np
from mrr_joint_driver.driver_core import DriverConfig, DriverCore
from mrr_model.modules import module_class, module_table
from mrr_protocol.bus_timing import frame_bits, worst_case_frame_bits
from mrr_protocol.codec import Frame, Mode
from mrr_sim.joint_plant import JointPlant
from mrr_sim.module_firmware import FirmwareConfig, ModuleFirmware, firmware_config

from mrr_protocol import codec


def _worst(frame: Frame) -> int:
    return worst_case_frame_bits(codec.frame_length(frame))


def budget(
    modules: int,
    interval: int,
    *,
    rate: float,
    load: float,
    bitrate: float,
    heartbeat_period: float,
) -> dict[str, Any]:
    """Worst-case figures of one cycle variant (``interval`` 1 = classic)."""
    per_frame = {f.name: _worst(f) for f in (Frame.COMMAND, Frame.STATE, Frame.STATUS)}
    frames_per_module = 2.0 + 1.0 / interval
    bits_per_module = per_frame["COMMAND"] + per_frame["STATE"] + per_frame["STATUS"] / interval
    bits_per_cycle = modules * bits_per_module
    heartbeat_bits_per_s = modules * _worst(Frame.MODULE_HEARTBEAT) / heartbeat_period
    at_rate = (bits_per_cycle * rate + heartbeat_bits_per_s) / bitrate
    return {
        "status_interval": interval,
        "frames_per_module_per_cycle": round(frames_per_module, 4),
        "frames_per_cycle": round(modules * frames_per_module, 4),
        "worst_case_bits_per_frame": per_frame,
        "worst_case_bits_per_module_per_cycle": round(bits_per_module, 2),
        "worst_case_bits_per_cycle": round(bits_per_cycle, 2),
        "heartbeat_bits_per_s": round(heartbeat_bits_per_s, 1),
        f"worst_case_load_at_{rate:g}_hz": round(at_rate, 4),
        f"max_rate_hz_within_{load:.0%}": math.floor(
            (load * bitrate - heartbeat_bits_per_s) / bits_per_cycle
        ),
        f"max_rate_hz_within_{load:.0%}_without_heartbeats": math.floor(
            load * bitrate / bits_per_cycle
        ),
    }


def simulate(
    assembly: str, interval: int, rate: float, seconds: float, bitrate: float
) -> dict[str, Any]:
    """Hold POSITION with every module of ``assembly`` for ``seconds``; measured figures."""
    table = module_table(assembly)
    cores: list[DriverCore] = []
    firmwares: list[ModuleFirmware] = []
    plants: list[JointPlant] = []
    for index, spec in enumerate(table.values()):
        facts = module_class(spec.module_type)
        cores.append(
            DriverCore(
                DriverConfig(
                    spec.name,
                    spec.node_id,
                    spec.rated_torque,
                    spec.position_min,
                    spec.position_max,
                    control_rate=rate,
                    status_interval=interval,
                ),
                facts.nominal_friction,
            )
        )
        firmwares.append(
            ModuleFirmware(
                firmware_config(spec.module_type, spec.node_id),
                np.random.default_rng(index + 1),
            )
        )
        plants.append(JointPlant(facts.rotor_inertia, 0.3, position=0.1 * (index + 1)))
    bits = 0
    ticks = round(seconds * 1000.0)
    every = round(1000.0 / rate)
    t = 0.0

    def deliver(frames: list[tuple[int, bytes]], now: float) -> int:
        """Put frames on the shared 'bus': every node sees them; returns their bits."""
        total = 0
        for arbitration_id, data in frames:
            total += frame_bits(arbitration_id, data)
            for firmware in firmwares:
                firmware.receive(arbitration_id, data, now)
            for core in cores:
                core.on_frame(arbitration_id, data, now)
        return total

    entered = False
    start_counting = round(0.5 * 1000.0)  # after connecting and configuring
    for tick in range(ticks):
        # the firmware tick first: a STATE never precedes the module's first encoder reading
        for firmware, plant in zip(firmwares, plants, strict=True):
            actuation = firmware.control(t, plant.measure())
            plant.apply(actuation.motor_torque, actuation.brake_engaged)
            plant.step(0.001)
        spontaneous = [frame for firmware in firmwares for frame in firmware.drain()]
        sent = deliver(spontaneous, t)
        if tick >= start_counting:
            bits += sent
        if tick % every == 0:
            if not entered and all(core.connected for core in cores) and tick > 100:
                entered = all(core.set_mode(Mode.POSITION)[0] for core in cores)
            out: list[tuple[int, bytes]] = []
            for core in cores:
                out += core.cycle(t)
            sent = deliver(out, t)
            replies = [frame for firmware in firmwares for frame in firmware.drain()]
            sent += deliver(replies, t)
            if tick >= start_counting:
                bits += sent
        t += 0.001
    counted = (ticks - start_counting) / 1000.0
    ages = sorted(a for firmware in firmwares for a in firmware.ages)

    def pick(q: float) -> float:
        return ages[min(len(ages) - 1, int(q * len(ages)))] * 1e3 if ages else math.nan

    totals = {
        name: sum(getattr(core.counters, name) for core in cores)
        for name in (
            "module_lost",
            "dropped_frames",
            "sequence_resyncs",
            "bus_conflicts",
            "implausible_frames",
        )
    }
    return {
        "seconds_measured": round(counted, 3),
        "all_in_position": all(core.mode is Mode.POSITION for core in cores),
        "status_interval_in_firmware": [int(f.config.status_interval) for f in firmwares],
        "measured_load": round(bits / (bitrate * counted), 4),
        **totals,
        "sensor_to_actuation_p50_ms": round(pick(0.5), 3),
        "sensor_to_actuation_p99_ms": round(pick(0.99), 3),
        "sensor_to_actuation_max_ms": round(ages[-1] * 1e3, 3) if ages else None,
    }


def main(argv: list[str] | None = None) -> int:
    """Print the bus-rate figures as JSON."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--assembly", default="thesis_arm", help="assembly (module table)")
    parser.add_argument("--rate", type=float, default=250.0, help="cycle rate for the load, Hz")
    parser.add_argument("--load", type=float, default=0.70, help="bus load ceiling, 0..1")
    parser.add_argument("--bitrate", type=float, default=1_000_000.0, help="bit/s")
    parser.add_argument(
        "--intervals",
        type=int,
        nargs="+",
        default=[1, 2, 4, 8],
        help="status intervals N (1 = the classic cycle)",
    )
    parser.add_argument(
        "--simulate",
        type=float,
        default=0.0,
        metavar="SECONDS",
        help="also hold POSITION with drivers + emulated firmware this long per variant",
    )
    args = parser.parse_args(argv)
    modules = len(module_table(args.assembly))
    defaults = FirmwareConfig(node_id=1, rated_torque=1.0, rotor_inertia=1.0)
    variants: dict[str, Any] = {}
    for interval in args.intervals:
        name = "classic" if interval == 1 else f"lean_{interval}"
        entry = budget(
            modules,
            interval,
            rate=args.rate,
            load=args.load,
            bitrate=args.bitrate,
            heartbeat_period=defaults.heartbeat_period,
        )
        if args.simulate > 0.0:
            entry["simulated_at_rate"] = simulate(
                args.assembly, interval, args.rate, args.simulate, args.bitrate
            )
        variants[name] = entry
    print(
        json.dumps(
            {
                "assembly": args.assembly,
                "modules": modules,
                "bitrate": args.bitrate,
                "rate_hz": args.rate,
                "load_ceiling": args.load,
                "variants": variants,
            },
            indent=2,
        )
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
