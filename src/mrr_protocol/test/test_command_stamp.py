"""The order of a ~/command against the last mode switch, by its stamp."""

from __future__ import annotations

from mrr_protocol.command_stamp import UNSTAMPED, stale_after_switch, stamp_seconds


def test_a_command_stamped_at_or_before_the_switch_is_stale():
    assert stale_after_switch(9.999, 10.0)
    assert stale_after_switch(10.0, 10.0)  # one sim clock step: cannot be ordered
    assert not stale_after_switch(10.001, 10.0)


def test_no_stamp_an_unstamped_message_and_an_unknown_switch_are_never_stale():
    assert not stale_after_switch(None, 10.0)
    assert not stale_after_switch(UNSTAMPED, 10.0)
    assert not stale_after_switch(5.0, None)


def test_both_sides_convert_a_stamp_alike():
    sec, nanosec = divmod(1_767_000_000_123_456_789, 1_000_000_000)
    assert stamp_seconds(sec, nanosec) == stamp_seconds(1_767_000_000, 123_456_789)
    assert stamp_seconds(0, 0) == UNSTAMPED
