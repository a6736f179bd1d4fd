"""Bit packing of the protocol's frames, prepared once from the DBC (no ROS).

cantools reads the DBC and owns the signals' scaling (``conversion.raw_to_scaled`` and
``numeric_scaled_to_raw`` are called here, so the numbers are cantools' own). What this module
replaces is the per-frame generic path around them: cantools builds bitstruct formats, checks
every signal and copies dictionaries on each call, which cost 20-90 µs a frame on this host; a
control loop of six modules reads twelve frames and writes six every 4 ms. Every frame of this
protocol is little-endian integer signals in at most eight bytes, so a frame is one integer:
a signal is a shift and a mask.

:class:`Layout` handles such frames, multiplexed ones included; for anything else (a
big-endian or float signal, a value-table name, a multiplexer value the DBC does not know) it
returns None and :mod:`mrr_protocol.codec` falls back to cantools, whose errors then stand.
``test_codec.py`` checks the two against each other on random frames.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class _Field:
    name: str
    start: int
    length: int
    signed: bool
    conversion: Any
    lowest: float
    highest: float
    #: multiplexer values that select this signal (None: always present)
    mux_ids: frozenset[int] | None


class Layout:
    """The packing of one DBC message (a cantools ``Message``)."""

    def __init__(self, message: Any) -> None:
        self.length = int(message.length)
        fields = []
        supported = self.length <= 8
        mux: _Field | None = None
        for signal in message.signals:
            if signal.byte_order != "little_endian" or signal.is_float:
                supported = False
            scale = abs(signal.conversion.scale)
            field = _Field(
                name=signal.name,
                start=int(signal.start),
                length=int(signal.length),
                signed=bool(signal.is_signed),
                conversion=signal.conversion,
                lowest=-float("inf") if signal.minimum is None else signal.minimum - scale * 1e-6,
                highest=float("inf") if signal.maximum is None else signal.maximum + scale * 1e-6,
                mux_ids=None
                if signal.multiplexer_ids is None
                else frozenset(int(v) for v in signal.multiplexer_ids),
            )
            if signal.is_multiplexer:
                mux = field
            fields.append(field)
        self.supported = supported
        self._mux = mux
        self._fields = tuple(fields)
        #: the signals of each multiplexer value (or of the frame, without one)
        self._selected: dict[int | None, tuple[_Field, ...]] = {}
        if mux is None:
            self._selected[None] = self._fields
        elif supported:
            # the multiplexer values cantools accepts: those some signal lists, and those it
            # knows otherwise (a value that selects no signal); asked once, by decoding
            ids = set()
            for value in range(1 << mux.length):
                probe = (value << mux.start).to_bytes(self.length, "little")
                try:
                    message.decode(probe, decode_choices=False, scaling=True)
                except Exception:  # cantools' DecodeError: not a value of this frame
                    continue
                ids.add(value)
            for value in ids:
                self._selected[value] = tuple(
                    f for f in fields if f.mux_ids is None or value in f.mux_ids
                )

    @staticmethod
    def _raw(word: int, field: _Field) -> int:
        raw = (word >> field.start) & ((1 << field.length) - 1)
        if field.signed and raw >> (field.length - 1):
            raw -= 1 << field.length
        return raw

    def decode(self, payload: bytes) -> dict[str, Any] | None:
        """Physical values by signal name, as cantools decodes them; None: ask cantools."""
        if not self.supported or len(payload) != self.length:
            return None
        word = int.from_bytes(payload, "little")
        key = None
        if self._mux is not None:
            key = self._raw(word, self._mux)
        selected = self._selected.get(key)
        if selected is None:
            return None  # cantools raises its error
        raw = self._raw
        return {
            f.name: f.conversion.raw_to_scaled(raw(word, f), decode_choices=False) for f in selected
        }

    def encode(self, values: dict[str, Any]) -> bytes | str | None:
        """The payload for ``values``; a reason string when they are wrong; None: ask cantools.

        Checks what cantools' strict encoding checks: exactly the signals the frame (and its
        multiplexer value) has, each a number within the DBC range.
        """
        if not self.supported:
            return None
        key = None
        if self._mux is not None:
            mux_value = values.get(self._mux.name)
            if not isinstance(mux_value, int) or isinstance(mux_value, bool):
                return None
            key = mux_value
        selected = self._selected.get(key)
        if selected is None:
            return None  # cantools raises its error
        if len(values) != len(selected) or any(f.name not in values for f in selected):
            names = sorted(f.name for f in selected)
            return f"expected the signals {names}, got {sorted(values)}"
        word = 0
        for f in selected:
            value = values[f.name]
            if isinstance(value, str):
                return None  # a value-table name: cantools resolves it
            try:
                inside = f.lowest <= value <= f.highest
            except TypeError:
                return f"signal {f.name!r} = {value!r} is no number"
            if not inside:
                return f"signal {f.name!r} = {value} is outside the DBC range"
            raw = int(f.conversion.numeric_scaled_to_raw(value))
            word |= (raw & ((1 << f.length) - 1)) << f.start
        return word.to_bytes(self.length, "little")
