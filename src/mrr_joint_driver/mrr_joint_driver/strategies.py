"""The names of the PASSIVE strategies a joint driver offers: the one list of them.

Everything that names a strategy takes it from here: the host compensator
(:mod:`mrr_joint_driver.passive`), the driver core, the ``mrr mode`` command, and, checked by
``mrr_bringup/test/test_strategy_list.py``, the comments of ``SetMode.srv`` and
``ModuleState.msg`` and the README. This module imports nothing, so the command line can
read it without loading the driver.
"""

from __future__ import annotations

#: Strategies the host's friction compensator runs (mrr_joint_driver.passive, thesis 2.2, 6.3).
HOST_STRATEGIES: tuple[str, ...] = ("trend", "model", "torque_feedback")
#: PASSIVE on the module's own torque loop (driver parameter ``torque_loop``): the output
#: torque sensor, not a friction model, takes up the drive friction.
LOOP_STRATEGY = "torque_loop"
#: Every PASSIVE strategy a driver offers, in the order the docs list them.
DRIVER_STRATEGIES: tuple[str, ...] = (*HOST_STRATEGIES, LOOP_STRATEGY)
#: One line per strategy, for help texts.
STRATEGY_HELP: dict[str, str] = {
    "trend": "constant torque along a given motion trend (--trend +1/-1; thesis 2.2.1)",
    "model": "friction model compensation, trend from the torque sensor (thesis 6.3)",
    "torque_feedback": "model plus torque-sensor feedback (beyond the thesis)",
    "torque_loop": "the module's own torque loop on its sensor; needs driver torque_loop",
}
