"""A ``~/command`` against the last mode switch, by its header stamp (PROTOCOL.md, ``~/command``).

A command means something only in the mode it was sent for: a torque (N·m) taken after a switch
to POSITION would be read as a position (rad). A command that reaches a joint driver or the
wrist node after a switch may have been sent before it (a stream that ran up to the switch,
messages that overtook the ``~/set_mode`` call, a queue the cycle takes after the switch). The
receiver remembers its node clock's time when it accepted the last switch; a command stamped
at or before that time is stale: dropped, counted, never applied. No ROS here: the nodes
convert the stamps, the cores decide.

Times are seconds on the clock the commanders stamp with: the node clock, sim time under
``use_sim_time``. Both sides convert with :func:`stamp_seconds`, so equal stamps compare equal.
"""

from __future__ import annotations

#: The stamp of an unstamped command (``header.stamp`` left at zero, as a simple script or
#: ``ros2 topic pub`` without ``now`` sends it): it cannot be ordered against a switch, so it is
#: accepted as before, counted, and reported once.
UNSTAMPED = 0.0


def stamp_seconds(sec: int, nanosec: int) -> float:
    """A ``builtin_interfaces/Time`` (``sec``, ``nanosec``) as seconds."""
    return sec + nanosec * 1e-9


def stale_after_switch(stamp: float | None, switched_at: float | None) -> bool:
    """Whether a command stamped ``stamp`` was meant for the mode before the last switch.

    Args:
        stamp: the command's header stamp, s; None for a command that came with no message (a
            node of the same process, on the control loop: in order with the switches by
            construction); :data:`UNSTAMPED` for an unstamped message.
        switched_at: the receiver's clock when it accepted the last switch, s (None: no switch
            with a known time yet).

    A stamp equal to the switch time is stale too: under sim time the clocks advance in steps of
    the ``/clock`` period (20 ms in the bring-up's graphs), so a command stamped in the same step
    as the switch may have been sent before it. Dropping it errs on the safe side: the joint
    keeps its bumpless entry for at most one step, until the commander's clock moves on.
    """
    if stamp is None or stamp == UNSTAMPED or switched_at is None:
        return False
    return stamp <= switched_at
