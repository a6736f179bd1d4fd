"""What the recorder could not keep, per topic: counted, reported, stored with the bag.

No rclpy here: the recorder node feeds a :class:`LossLedger` and reports what it holds.

Three ways a message published on a recorded topic can miss the bag, each counted apart:

* **missed**: the middleware reports it lost before it reached the subscription (rclpy's
  message-lost event, ``QoSMessageLostInfo.total_count``; a best-effort sample that did not
  arrive).
* **queue_overflow**: it reached the subscription's history but was overwritten before the
  recorder took it (keep-last history, recorder too slow). DDS reports no event for that; the
  publisher's sequence numbers (``publication_sequence_number`` of the message info, +1 per
  message a publisher sends) show it as a gap. A gap counts every message the topic's publisher
  sent and the recorder did not take, the middleware's losses included, so the overflow is what
  the gaps hold beyond the ``missed`` ones. rclpy gives no publisher id with a message, so the
  gaps are counted while the topic's subscription has exactly one matched publisher; with
  several (``/diagnostics``) the sequences interleave, the check is off
  (``sequence_checked: false``) and only ``missed`` counts. A publisher that matches while
  messages are taken undoes the gaps of that take (:meth:`LossLedger.rollback`).
* **write_errors**: taken, but the bag could not be written (``OSError``: disk full...).

Before a publisher's first message the recorder took (sequence number ``s``), ``s - 1`` messages
were sent: before the subscription matched (a volatile late joiner was never meant to have
them) or lost after it. The middleware reports the latter (a reliable reader delivers a message
only once the ones before it have arrived or been declared lost), so ``lost_before_first`` is
``min(s - 1, message-lost events not yet explained)``, read when that first message is taken.
It can over-count by the losses of later messages reported while the first one waited in the
queue (less than one drain period's worth).

The report lives in metadata.yaml's ``custom_data`` (rosbag2's map of strings, version 6 and
later; rosbags reads it, as ``Reader(bag).storage.metadata.custom``): ``mrr.recorder.lost``
(the total) and ``mrr.recorder.loss`` (JSON, per topic).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator, Mapping
from dataclasses import asdict, dataclass, fields

#: custom_data key of the total count of messages lost (a decimal string).
LOST_KEY = "mrr.recorder.lost"
#: custom_data key of the per-topic report (JSON).
REPORT_KEY = "mrr.recorder.loss"


@dataclass
class TopicLoss:
    """One topic's account. Counts are messages.

    Attributes:
        received: taken from the subscription.
        missed: reported lost by the middleware (message-lost event).
        sequence_gaps: missing from the publisher's sequence numbers after its first message.
        lost_before_first: lost before the publisher's first message (see the module docstring).
        write_errors: taken but not written.
        sequence_checked: false while the topic had several publishers (gaps not counted).
    """

    received: int = 0
    missed: int = 0
    sequence_gaps: int = 0
    lost_before_first: int = 0
    write_errors: int = 0
    sequence_checked: bool = True

    @property
    def queue_overflow(self) -> int:
        """Sequence losses the middleware did not report: overwritten in the history."""
        return max(0, self.lost_before_first + self.sequence_gaps - self.missed)

    @property
    def lost(self) -> int:
        """Every message published and not in the bag, as far as it can be known."""
        return self.missed + self.queue_overflow + self.write_errors

    def to_dict(self) -> dict[str, int | bool]:
        """The report's entry for this topic."""
        data: dict[str, int | bool] = asdict(self)
        data["queue_overflow"] = self.queue_overflow
        data["lost"] = self.lost
        return data


class _Sequence:
    """The last sequence number seen from a topic's publisher, and the gaps counted."""

    __slots__ = ("before_first", "count", "explained", "gaps", "last")

    def __init__(self) -> None:
        self.last = 0  # 0: no baseline yet
        self.gaps = 0
        self.count = 0
        self.before_first = 0
        self.explained = 0  # message-lost events accounted for by a gap or a stream start


class LossLedger:
    """Loss accounts of every recorded topic (see the module docstring).

    Args:
        missed_now: the middleware's message-lost total of a topic's subscription, since the
            ledger started (called at a stream's first message, at gaps and for reports).
    """

    def __init__(self, missed_now: Callable[[str], int] = lambda _name: 0) -> None:
        self._missed_now = missed_now
        self._topics: dict[str, TopicLoss] = {}
        self._sequences: dict[str, _Sequence] = {}
        self._multi: set[str] = set()

    def topic(self, name: str) -> TopicLoss:
        """The account of ``name`` (created empty)."""
        account = self._topics.get(name)
        if account is None:
            account = self._topics[name] = TopicLoss()
            self._sequences[name] = _Sequence()
        return account

    def received(self, name: str, sequence: int | None) -> None:
        """One message taken; ``sequence`` is its publication sequence number (None/0: unknown).

        Called for every message: the common case (``sequence`` one past the last) costs two
        look-ups and a comparison.
        """
        seq = self._sequences[name]
        seq.count += 1
        if sequence and seq.last and sequence == seq.last + 1:
            seq.last = sequence
            return
        self._sequence_step(name, seq, sequence)

    def _sequence_step(self, name: str, seq: _Sequence, sequence: int | None) -> None:
        if not sequence or name in self._multi:
            seq.last = 0
            return
        missed = self._missed_now(name)
        if seq.last and sequence > seq.last:
            seq.gaps += sequence - seq.last - 1
        else:  # first message, or a new publisher (its sequence starts again)
            seq.before_first += min(sequence - 1, max(0, missed - seq.explained))
        seq.explained = missed
        seq.last = sequence

    def set_publisher_count(self, name: str, count: int) -> None:
        """The topic's publisher count, from graph discovery: several turn the gap check off.

        A change of publishers also ends the current sequence (the next message starts one).
        """
        account = self.topic(name)
        several = count > 1
        if several != (name in self._multi):
            self._sequences[name].last = 0
            if several:
                self._multi.add(name)
            else:
                self._multi.discard(name)
        if several:
            account.sequence_checked = False

    def mark(self, name: str) -> tuple[int, int]:
        """The topic's sequence counts now, for :meth:`rollback`."""
        seq = self._sequences[name]
        return seq.gaps, seq.before_first

    def rollback(self, name: str, mark: tuple[int, int]) -> None:
        """Undo the sequence counts since ``mark`` (the topic's publishers changed meanwhile).

        The messages stay received; the next one starts a new sequence.
        """
        seq = self._sequences[name]
        seq.gaps, seq.before_first = mark
        seq.last = 0

    def write_failed(self, name: str, count: int = 1) -> None:
        """``count`` messages of ``name`` taken but not written."""
        self.topic(name).write_errors += count

    def accounts(self) -> Iterator[tuple[str, TopicLoss]]:
        """(topic, account) pairs, sorted by topic, with gap and received counts up to date."""
        for name in sorted(self._topics):
            yield name, self._current(name)

    def _current(self, name: str) -> TopicLoss:
        account = self._topics[name]
        seq = self._sequences[name]
        account.sequence_gaps, account.received = seq.gaps, seq.count
        account.lost_before_first = seq.before_first
        account.missed = self._missed_now(name)
        return account

    @property
    def lost(self) -> int:
        """All topics' lost messages."""
        return sum(account.lost for _, account in self.accounts())

    def custom_data(self) -> dict[str, str]:
        """The ``custom_data`` entries of metadata.yaml (see the module docstring)."""
        report = {name: account.to_dict() for name, account in self.accounts()}
        return {LOST_KEY: str(self.lost), REPORT_KEY: json.dumps(report, sort_keys=True)}

    def summary_lines(self) -> list[str]:
        """One line per topic that lost anything, for the log (empty: nothing lost)."""
        return [
            f"{name}: lost {a.lost} of {a.received + a.lost} (missed {a.missed}, "
            f"queue overflow {a.queue_overflow}, write errors {a.write_errors})"
            for name, a in self.accounts()
            if a.lost
        ]


def loss_from_custom_data(custom_data: Mapping[str, str] | None) -> dict[str, TopicLoss] | None:
    """The per-topic report a recorder stored in metadata.yaml (None: the bag has none).

    Raises:
        ValueError: the entry is there but is not the report's JSON.
    """
    text = (custom_data or {}).get(REPORT_KEY)
    if text is None:
        return None
    names = {f.name for f in fields(TopicLoss)}
    try:
        raw = json.loads(text)
        return {
            topic: TopicLoss(**{k: v for k, v in entry.items() if k in names})
            for topic, entry in raw.items()
        }
    except (json.JSONDecodeError, AttributeError, TypeError) as exc:
        raise ValueError(f"custom_data {REPORT_KEY} is not a loss report: {exc}") from exc
