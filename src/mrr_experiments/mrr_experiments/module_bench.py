"""A joint module on a test bench, reached the way the driver reaches it: through its firmware.

The physics takes the real path of the driver:

    DriverCore (250 Hz) --COMMAND/REQUEST bytes (DBC codec)--> ModuleFirmware (1 kHz)
        ModuleFirmware.control(now, JointPlant.measure()) -> Actuation -> JointPlant.step
    DriverCore <--STATE/STATUS/heartbeat bytes (DBC codec)-- ModuleFirmware

:class:`~mrr_joint_driver.driver_core.DriverCore` runs its host modes exactly as on the robot
(PASSIVE on the module's TORQUE mode with its :class:`~mrr_joint_driver.passive.PassiveCompensator`
fed from the decoded STATE frames: quantised encoder position, the firmware's filtered velocity
estimate, the noisy output torque sensor). :class:`~mrr_sim.module_firmware.ModuleFirmware` runs
its modes, 1 kHz torque loop clamped to the rating, sensor noise and encoder quantisation, and
:class:`~mrr_sim.joint_plant.JointPlant` integrates (J_m + J_l) qdd = tau_m - tau_f + tau_ext
with the truth friction. Frames pass as the bytes a bus would carry, handed directly between the
core's frame API (:meth:`DriverCore.cycle` / :meth:`DriverCore.on_frame`) and the firmware's
(:meth:`ModuleFirmware.receive` / :meth:`ModuleFirmware.drain`), so no python-can bus (and no
thread, no wall clock) is involved: everything runs on the bench's simulated time.

The bench's own instrument is the plant truth (``position``, ``velocity``, ``external_torque``):
that is what the thesis's experimenter measured with the external torque; the driver never sees
it (``measured_position``, ``measured_velocity``, ``sensed_torque`` are the driver's view).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from mrr_joint_driver.driver_core import DriverConfig, DriverCore, Mode
from mrr_joint_driver.exceptions import DriverError
from mrr_joint_driver.passive import PassiveCompensator, PassiveTuning
from mrr_model.friction import FrictionParams
from mrr_sim.joint_friction import JointFriction
from mrr_sim.joint_plant import JointPlant
from mrr_sim.module_firmware import MODULE_TYPES, ModuleFirmware, firmware_config

#: CAN node id of the module on the bench.
BENCH_NODE_ID = 1
#: The bench joint turns continuously (the thesis rotated it over 0..360 deg): setpoint limits
#: and limit switches are placed out of reach of any experiment, rad.
BENCH_TRAVEL = 50.0
#: Physics (firmware loop) period, s.
PHYSICS_DT = 1e-3

#: One bench sample for ``record``: (time s, position rad, velocity rad/s, tau_ext N·m,
#: motor torque N·m), truth values.
Sample = tuple[float, float, float, float, float]


class BenchError(DriverError):
    """The bench could not bring the module up or switch its mode."""


@dataclass(frozen=True)
class BenchPhysics:
    """Physical data of the bench module.

    Attributes:
        module_type: Firmware module type ("large" or "mrr2", ``mrr_sim.module_firmware``).
        motor_inertia: Reflected motor-side inertia J_m, kg·m².
        link_inertia: Link-side inertia J_l on the output, kg·m².
        rated_torque: Module rating, N·m (the firmware clamps its torque loop to it).
        sensor_noise: Output torque sensor noise standard deviation, N·m.
    """

    module_type: str
    motor_inertia: float
    link_inertia: float
    rated_torque: float
    sensor_noise: float


class PlantReadout:
    """The bench's instrument: true quantities of ``self.plant`` (a JointPlant).

    Shared by the benches; the driver never reads these, only the experimenter does.
    """

    plant: JointPlant

    @property
    def time(self) -> float:
        """Bench time, s."""
        return self.plant.time

    @property
    def position(self) -> float:
        """True joint position, rad."""
        return self.plant.position

    @property
    def velocity(self) -> float:
        """True joint velocity, rad/s (exactly 0.0 while stuck)."""
        return self.plant.velocity

    @property
    def motor_torque(self) -> float:
        """Motor torque applied in the last plant step, N·m."""
        return self.plant.motor_torque

    @property
    def inertia(self) -> float:
        """J_m + J_l, kg·m²."""
        return self.plant.inertia


class ModuleBench(PlantReadout):
    """Driver core + emulated firmware + 1-DoF plant on one simulated clock.

    Args:
        physics: Module type, inertias, rating and sensor noise.
        friction: Truth friction of the plant (the driver never reads it).
        nominal: The driver's nominal friction model for PASSIVE.
        tuning: Tuning of the driver's passive compensator.
        rng: Random generator of the firmware's sensor noise; None for noise-free sensors.
        position: Start position of the joint, rad.
        driver_rate: The driver's cycle rate, Hz (the firmware runs at 1 / PHYSICS_DT).

    Raises:
        BenchError: if the driver does not connect to the firmware and configure it.
    """

    def __init__(
        self,
        physics: BenchPhysics,
        friction: JointFriction,
        nominal: FrictionParams,
        *,
        tuning: PassiveTuning | None = None,
        rng: np.random.Generator | None = None,
        position: float = 0.0,
        driver_rate: float = 250.0,
        torque_loop: bool = False,
    ) -> None:
        if physics.module_type not in MODULE_TYPES:
            raise BenchError(
                f"unknown module type '{physics.module_type}'; known: {sorted(MODULE_TYPES)}"
            )
        self.physics = physics
        self.dt = PHYSICS_DT
        self.external_torque = 0.0
        noise = physics.sensor_noise if rng is not None else 0.0
        config = firmware_config(
            physics.module_type,
            BENCH_NODE_ID,
            rated_torque=physics.rated_torque,
            torque_noise=noise,
            current_noise=0.0 if rng is None else 0.005,
            position_min=-BENCH_TRAVEL,
            position_max=BENCH_TRAVEL,
            limit_switch_min=-BENCH_TRAVEL - 1.0,
            limit_switch_max=BENCH_TRAVEL + 1.0,
            control_period=PHYSICS_DT,
        )
        self.firmware = ModuleFirmware(config, rng if rng is not None else np.random.default_rng(0))
        self.plant = JointPlant(
            physics.motor_inertia,
            physics.link_inertia,
            friction=friction,
            position=position,
            external_torque=lambda _q, _t: self.external_torque,
        )
        factory = functools.partial(PassiveCompensator, tuning=tuning or PassiveTuning())
        self.core = DriverCore(
            DriverConfig(
                module="bench",
                node_id=BENCH_NODE_ID,
                rated_torque=physics.rated_torque,
                position_min=-BENCH_TRAVEL,
                position_max=BENCH_TRAVEL,
                control_rate=driver_rate,
                torque_loop=torque_loop,
            ),
            nominal,
            compensator_factory=factory,
        )
        self.steps_per_cycle = max(1, round(1.0 / (driver_rate * self.dt)))
        self.cycle_dt = self.steps_per_cycle * self.dt
        self._tick = 0
        #: the experiment's command (setpoint, feed-forward), re-sent every driver cycle as a
        #: commander streams it: a TORQUE command the driver does not hear again expires
        self._streamed: tuple[float, float] | None = None
        self._connect()

    # ------------------------------------------------------------------ the wiring
    def _deliver(self, frames: list[tuple[int, bytes]], now: float) -> None:
        for arbitration_id, data in frames:
            self.core.on_frame(arbitration_id, data, now)

    def _driver_cycle(self, now: float) -> None:
        if self._streamed is not None:
            self.core.command(*self._streamed, now)
        for arbitration_id, data in self.core.cycle(now):
            self.firmware.receive(arbitration_id, data, now)
        self._deliver(self.firmware.drain(), now)

    def step(self) -> None:
        """One firmware period: a driver cycle when due, the firmware loop, the plant step."""
        now = self.plant.time
        if self._tick % self.steps_per_cycle == 0:
            self._driver_cycle(now)
        actuation = self.firmware.control(now, self.plant.measure())
        self._deliver(self.firmware.drain(), now)
        self.plant.apply(actuation.motor_torque, actuation.brake_engaged)
        self.plant.step(self.dt)
        self._tick += 1

    def cycle(self) -> None:
        """Run until just before the next driver cycle (one driver period of physics)."""
        for _ in range(self.steps_per_cycle - self._tick % self.steps_per_cycle):
            self.step()

    def _connect(self, timeout: float = 1.0) -> None:
        for _ in range(round(timeout / self.cycle_dt)):
            self.cycle()
            if self.core.connected and self.core.config_status == "ok":
                return
        raise BenchError(
            f"driver did not connect to the bench module within {timeout} s "
            f"(connected={self.core.connected}, module config: {self.core.config_status})"
        )

    # ------------------------------------------------------------------ host modes
    def _switch(self, mode: Mode, strategy: str = "", trend: int = 0) -> None:
        self._streamed = None
        ok, message = self.core.set_mode(int(mode), strategy, trend)
        if not ok:
            raise BenchError(f"cannot switch the bench module to {mode.name}: {message}")

    def torque_mode(self, torque: float = 0.0) -> None:
        """Host TORQUE mode with motor torque ``torque``, N·m (switches bumplessly if needed)."""
        if self.core.mode is not Mode.TORQUE:
            self._switch(Mode.TORQUE)
        ok, message = self.core.command(torque, 0.0)
        if not ok:
            raise BenchError(f"torque command refused: {message}")
        self._streamed = (torque, 0.0)

    def passive_mode(self, strategy: str, trend: int = 0, feedforward: float = 0.0) -> None:
        """Host PASSIVE mode with ``strategy``, motion ``trend`` and gravity ``feedforward``."""
        # PASSIVE -> PASSIVE changes only the strategy (and trend), bumplessly, as a
        # ~/set_mode call does: the core knows every strategy, the module loop's too.
        self._switch(Mode.PASSIVE, strategy, trend)
        ok, message = self.core.command(0.0, feedforward)
        if not ok:
            raise BenchError(f"feed-forward refused: {message}")
        self._streamed = (0.0, feedforward)

    def run(
        self,
        duration: float,
        external_torque: Callable[[float], float] = lambda _t: 0.0,
        *,
        stop: Callable[[ModuleBench], bool] | None = None,
        record: list[Sample] | None = None,
    ) -> None:
        """Run the bench for ``duration`` s with tau_ext(t since the call) on the link, N·m.

        Args:
            duration: Run time, s.
            external_torque: External torque on the output link as a function of time, N·m.
            stop: Optional predicate checked after every physics step; the run ends once true.
            record: Optional list receiving one truth :data:`Sample` per physics step.
        """
        t0 = self.plant.time
        for _ in range(round(duration / self.dt)):
            self.external_torque = external_torque(self.plant.time - t0)
            self.step()
            if record is not None:
                record.append(
                    (
                        self.plant.time,
                        self.plant.position,
                        self.plant.velocity,
                        self.external_torque,
                        self.plant.motor_torque,
                    )
                )
            if stop is not None and stop(self):
                return

    # ------------------------------------------------------------------ the driver's view
    @property
    def measured_position(self) -> float:
        """Position from the last STATE frame (quantised encoder), rad."""
        return self.core.module.position

    @property
    def measured_velocity(self) -> float:
        """Velocity from the last STATE frame (firmware estimate, 1 mrad/s LSB), rad/s."""
        return self.core.module.velocity

    @property
    def sensed_torque(self) -> float:
        """Output torque sensor from the last STATE frame (noisy, 0.01 N·m LSB), N·m."""
        return self.core.module.torque

    @property
    def torque_command(self) -> float:
        """The motor torque the driver commanded in its last cycle, N·m."""
        return self.core.torque_command

    @property
    def rated_torque(self) -> float:
        """Module rating, N·m."""
        return self.physics.rated_torque

    @property
    def encoder_resolution(self) -> float:
        """Encoder resolution, rad per count."""
        return self.firmware.config.encoder_resolution
