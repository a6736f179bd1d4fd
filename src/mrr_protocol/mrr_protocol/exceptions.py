"""Errors of the MRR CAN protocol codec; each carries what was wrong."""

from __future__ import annotations


class ProtocolError(Exception):
    """Base class of every error the codec raises."""


class InvalidNodeId(ProtocolError):
    """A node id outside 1..127 (7 bits; 0 is the broadcast/base id)."""

    def __init__(self, node_id: int) -> None:
        self.node_id = node_id
        super().__init__(f"node id {node_id!r} is outside 1..127")


class UnknownFrameId(ProtocolError):
    """An arbitration id whose function code is not in the DBC, or an extended id."""

    def __init__(self, arbitration_id: int, reason: str) -> None:
        self.arbitration_id = arbitration_id
        super().__init__(f"arbitration id 0x{arbitration_id:X}: {reason}")


class MalformedFrame(ProtocolError):
    """A frame with a known id whose payload cannot be decoded (length, multiplexer, ...)."""

    def __init__(self, frame: str, node_id: int, data: bytes, reason: str) -> None:
        self.frame = frame
        self.node_id = node_id
        self.data = bytes(data)
        super().__init__(f"{frame} from node {node_id}, data {self.data.hex()!r}: {reason}")


class EncodeFailed(ProtocolError):
    """Signals that cannot be encoded: missing, unknown, NaN or out of the DBC range."""

    def __init__(self, frame: str, reason: str) -> None:
        self.frame = frame
        super().__init__(f"cannot encode {frame}: {reason}")
