"""The PyBullet sim's loop without ROS: CAN frames -> emulated firmware -> PyBullet joints.

Every CAN module the arm's description declares gets the emulated firmware of
:mod:`mrr_sim.module_firmware`, configured from the description (node id, module class, rated
torque, limits). The firmware's plant is the PyBullet joint it drives
(:meth:`mrr_sim.world.World.module_plants`; the DAUJ motors are motor plants coupled to the
wrist joints, :mod:`mrr_sim.pybullet_wrist`). One physics step::

    frames from the bus -> firmware.receive() -> replies sent at once
    for every module: actuation = firmware.control(t, plant.measure()); plant.apply(actuation)
    world.step()                         # 1 kHz fixed step
    periodic frames of every firmware -> bus

So the drivers see the same frames, in the same protocol, as from ``module_sim`` or hardware.
Time is the sim's own (``world.time``); :class:`Pacer` paces it to the wall clock by a real-time
factor, or lets it run free.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import can
import numpy as np
from mrr_protocol.can_io import FrameReader, RawFrame
from mrr_protocol.codec import NODE_ID_MASK

from mrr_sim.joint_plant import JointPlant
from mrr_sim.module_firmware import ModuleFirmware, firmware_config
from mrr_sim.sim_errors import SimConfigError
from mrr_sim.world import BulletJointPlant, World

#: Limit switches sit this far beyond the description's position limits, rad.
LIMIT_SWITCH_MARGIN = math.radians(2.0)


@dataclass
class SimModule:
    """One emulated module: its firmware, its plant and the URDF joints it moves."""

    name: str
    joints: tuple[str, ...]
    firmware: ModuleFirmware
    plant: BulletJointPlant | JointPlant


@dataclass
class SimCounters:
    """Traffic and timing counters of the sim loop."""

    rx_frames: int = 0
    #: datagrams on the bus that were not CAN frames (udp_multicast), skipped
    undecodable: int = 0
    tx_frames: int = 0
    send_errors: int = 0
    receive_errors: int = 0
    overruns: int = 0
    last_error: str = ""
    errors: list[str] = field(default_factory=list)


def build_modules(
    world: World, seed: int = 1, overrides: dict[str, float] | None = None
) -> list[SimModule]:
    """Firmware for every CAN module of the world's assembly, configured from the description.

    Args:
        world: the PyBullet world (its assembly and plants).
        seed: seed of the sensor noise (module k uses ``seed + node_id``).
        overrides: firmware configuration overrides for every module (e.g. watchdog_timeout).
    """
    modules = []
    plants = world.module_plants()
    for spec in world.assembly.can_modules:
        mid = 0.5 * (spec.lower + spec.upper)
        settings: dict[str, float] = {
            "rated_torque": spec.rated_torque,
            "position_min": spec.lower,
            "position_max": spec.upper,
            "limit_switch_min": spec.lower - LIMIT_SWITCH_MARGIN,
            "limit_switch_max": spec.upper + LIMIT_SWITCH_MARGIN,
            "home_switch_position": mid,
            "home_position": mid,
            "control_period": world.params.time_step,
        }
        settings.update(overrides or {})
        config = firmware_config(spec.module_class, spec.node_id, **settings)
        firmware = ModuleFirmware(config, np.random.default_rng(seed + spec.node_id))
        if world.wrist is not None and len(spec.joints) > 1:
            joints = spec.joints  # a DAUJ motor moves both wrist joints
        else:
            joints = (world.module_joint(spec.name),)
        modules.append(SimModule(spec.name, joints, firmware, plants[spec.name]))
    return modules


class ArmSim:
    """World + firmware + bus: the whole sim loop, one :meth:`step` per physics step.

    Args:
        world: the PyBullet world.
        bus: python-can bus the drivers are on (None: no bus, e.g. for a physics benchmark).
        seed: sensor-noise seed.
        overrides: firmware configuration overrides for every module.
        on_error: called with a message on a bus send/receive error (the node logs it).
    """

    def __init__(
        self,
        world: World,
        bus: can.BusABC | None,
        *,
        seed: int = 1,
        overrides: dict[str, float] | None = None,
        on_error: Callable[[str], None] | None = None,
    ) -> None:
        self.world = world
        self.bus = bus
        self._seed = seed
        self._overrides = dict(overrides or {})
        self.modules = build_modules(world, seed, overrides)
        self.by_node = {m.firmware.node_id: m for m in self.modules}
        self.counters = SimCounters()
        #: node ids whose CAN cable is cut (fault injection, :meth:`disconnect`)
        self.disconnected: frozenset[int] = frozenset()
        self._on_error = on_error or (lambda message: None)
        self._reader: FrameReader | None = None
        self.sense()

    def sense(self) -> None:
        """Run one firmware cycle on the present state without stepping the physics.

        A module's firmware runs from power-up, so it has read its encoder before the first
        host frame arrives; call this after the world is reset, too (the plants get the
        resulting actuation, which with the brake engaged is none).
        """
        now = self.world.time
        for module in self.modules:
            actuation = module.firmware.control(now, module.plant.measure())
            module.plant.apply(actuation.motor_torque, actuation.brake_engaged)
            module.firmware.drain()

    def reset(self) -> None:
        """Restore the world's initial state and power-cycle every emulated module.

        The modules come back OFF with their brakes engaged, as after switching the arm off
        and on; the sim time keeps running (a published clock never jumps back).
        """
        self.world.reset(keep_time=True)
        self.modules = build_modules(self.world, self._seed, self._overrides)
        self.by_node = {m.firmware.node_id: m for m in self.modules}
        self.sense()

    def disconnect(self, names: Iterable[str]) -> None:
        """Cut the CAN cable of the named modules (fault injection); reconnect all others.

        A cut module's frames are lost both ways: it hears no host frame and nothing it sends
        reaches the bus. Its firmware runs on, so its own host watchdog trips and it holds,
        then brakes, as a module whose cable came loose does.

        Raises:
            SimConfigError: a name that is not one of the modules.
        """
        by_name = {m.name: m.firmware.node_id for m in self.modules}
        unknown = sorted(set(names) - set(by_name))
        if unknown:
            raise SimConfigError(
                f"no module {', '.join(unknown)} to disconnect (modules: {', '.join(by_name)})"
            )
        self.disconnected = frozenset(by_name[n] for n in names)

    def _error(self, message: str) -> None:
        self.counters.last_error = message
        self._on_error(message)

    def _send(self, module: SimModule) -> None:
        frames = module.firmware.drain()
        if self.bus is None or module.firmware.node_id in self.disconnected:
            return
        for arbitration_id, data in frames:
            try:
                self.bus.send(
                    can.Message(arbitration_id=arbitration_id, data=data, is_extended_id=False),
                    timeout=0.005,
                )
                self.counters.tx_frames += 1
            except (can.CanError, OSError) as exc:
                self.counters.send_errors += 1
                self._error(f"CAN send failed: {exc}")

    def dispatch(self, message: can.Message | RawFrame) -> None:
        """Hand one received frame to the module it addresses and send its replies."""
        self.counters.rx_frames += 1
        if message.is_error_frame or message.is_extended_id:
            return
        module = self.by_node.get(message.arbitration_id & NODE_ID_MASK)
        if module is None or module.firmware.node_id in self.disconnected:
            return
        module.firmware.receive(message.arbitration_id, bytes(message.data), self.world.time)
        self._send(module)

    def receive(self, timeout: float = 0.0) -> int:
        """Serve the frames waiting on the bus; wait up to ``timeout`` s for the first.

        Frames are read with :class:`mrr_protocol.can_io.FrameReader`, which on
        ``udp_multicast`` reads the socket directly: every frame on the group reaches the sim,
        its own replies included (about 4,500 a second with six modules at 250 Hz).

        Returns:
            The number of frames handled.
        """
        if self.bus is None:
            if timeout > 0.0:
                time.sleep(timeout)
            return 0
        if self._reader is None:
            self._reader = FrameReader(self.bus)
        try:
            frames = self._reader.read(timeout=timeout)
        except (can.CanError, OSError, ValueError) as exc:
            self.counters.receive_errors += 1
            self._error(f"CAN receive failed: {exc}")
            return 0
        self.counters.undecodable = self._reader.undecodable
        for frame in frames:
            self.dispatch(frame)
        return len(frames)

    def close(self) -> None:
        """Release the bus reader (the bus itself is the caller's to shut down)."""
        if self._reader is not None:
            self._reader.close()
            self._reader = None

    def step(self) -> None:
        """One physics step: firmware control of every module, physics, periodic frames."""
        now = self.world.time
        for module in self.modules:
            actuation = module.firmware.control(now, module.plant.measure())
            module.plant.apply(actuation.motor_torque, actuation.brake_engaged)
        self.world.step()
        for module in self.modules:
            self._send(module)


class Pacer:
    """Paces sim time to the wall clock by a real-time factor, catching up at a bounded rate.

    After a stall (this process or the whole machine descheduled), sim time is behind the
    wall clock. The pacer then runs the sim at most ``catch_up`` times the pace until it is
    back on schedule, so that over any window longer than the recovery the factor is exact.
    It never bursts: the hosts are paced by the wall clock, and a firmware watchdog counting
    sim time would see their commands fall silent for as long as a burst lasted. At 1.25×
    a host sending every 4 ms wall is seen every 5 ms of sim time.

    Args:
        real_time_factor: sim seconds per wall second; 0 = as fast as possible.
        clock: wall clock, s (monotonic).
        max_lag: behind by more than this (wall s), the pacer gives the lag up and
            resynchronises (a stall this long is an outage, not jitter).
        catch_up: largest pace while behind, in multiples of ``real_time_factor`` (> 1).
    """

    #: Default of ``max_lag``, s.
    MAX_LAG = 1.0
    #: Default of ``catch_up``.
    CATCH_UP = 1.25

    def __init__(
        self,
        real_time_factor: float,
        clock: Callable[[], float] = time.monotonic,
        max_lag: float = MAX_LAG,
        catch_up: float = CATCH_UP,
    ):
        if real_time_factor < 0.0 or not math.isfinite(real_time_factor):
            raise ValueError(f"real_time_factor must be >= 0, got {real_time_factor}")
        if not max_lag >= 0.0:
            raise ValueError(f"max_lag must be >= 0 s, got {max_lag}")
        if not (catch_up > 1.0 and math.isfinite(catch_up)):
            raise ValueError(f"catch_up must be > 1, got {catch_up}")
        self.factor = real_time_factor
        self.clock = clock
        self.max_lag = max_lag
        self.catch_up = catch_up
        self.resyncs = 0
        self.restart(0.0)

    def restart(self, sim_time: float) -> None:
        """Pace from now on, starting at ``sim_time`` (after a reset or a factor change)."""
        self._wall0 = self.clock()
        self._sim0 = sim_time
        self._last_sim = sim_time  # sim time of the last step let go
        # while behind: (wall, sim) origin of the catch-up line of slope catch_up * factor
        self._catch_up_from: tuple[float, float] | None = None

    def wait_time(self, sim_time: float) -> float:
        """Wall seconds to wait before simulating up to ``sim_time`` (0: go now)."""
        if self.factor == 0.0:
            return 0.0
        now = self.clock()
        lag = now - (self._wall0 + (sim_time - self._sim0) / self.factor)
        if lag > self.max_lag:
            self.resyncs += 1
            self.restart(sim_time)
            return 0.0
        if lag <= 0.0:  # on schedule: wait for the due time
            self._catch_up_from = None
            wait = -lag
        else:  # behind: go, but along a line of catch_up times the pace from where it fell behind
            pace = self.factor * self.catch_up
            if self._catch_up_from is None:
                self._catch_up_from = (now - (sim_time - self._last_sim) / pace, self._last_sim)
            wall0, sim0 = self._catch_up_from
            wait = max(0.0, wall0 + (sim_time - sim0) / pace - now)
        if wait == 0.0:
            self._last_sim = sim_time
        return wait
