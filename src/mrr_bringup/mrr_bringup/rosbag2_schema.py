"""What rosbag2 (Jazzy) writes around the messages: schema text, QoS YAML and metadata.yaml.

Our bags must be interchangeable with ``ros2 bag record -s mcap``, so this module reproduces, in
plain Python and without rclpy, the three pieces of text rosbag2 generates:

* **Schema text** (``encoding: ros2msg``), as ``rosbag2_cpp::LocalMessageDefinitionSource`` builds
  it: the root ``.msg`` file verbatim from the package's share directory, then, for each dependency
  (found with rosbag2's own field-type regex, visited depth first in sorted order, each type once),
  a line of 80 ``=``, a line ``MSG: <pkg>/<Type>`` and that file verbatim. Types without a ``.msg``
  file fall back to ``.idl`` the same way rosbag2 does (``IDL: <pkg>/msg/<Type>`` headers).
* **Offered QoS profiles** (channel metadata ``offered_qos_profiles`` and the topic entries of
  ``metadata.yaml``), in the version-9 form: policy names as lower-case strings
  (``keep_last``, ``reliable``, ...), durations as ``{sec, nsec}``.
* **Bag metadata** (``metadata.yaml`` beside the files and the MCAP ``rosbag2`` metadata record),
  version 9, the layout of ``rosbag2_storage``'s YAML encoder.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from mrr_bringup.exceptions import MrrError

#: metadata.yaml version written by rosbag2 in Jazzy.
METADATA_VERSION = 9
#: ``rmw_time_t`` of RMW_DURATION_INFINITE, what rosbag2 writes for "no deadline/lifespan".
INFINITE_SEC = 9223372036
INFINITE_NSEC = 854775807
INFINITE_NS = INFINITE_SEC * 1_000_000_000 + INFINITE_NSEC

_SEPARATOR = "=" * 80 + "\n"

# rosbag2's MSG_FIELD_TYPE_REGEX: the first token of each line (with an optional array suffix)
# followed by whitespace. ASCII so that ``\s`` means what std::regex's ECMAScript ``\s`` means.
_MSG_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+", re.ASCII)
_IDL_INCLUDE = re.compile(r"(?:^|\n)#include\s+(?:\"|<)([a-zA-Z0-9_/]+)\.idl(?:\"|>)", re.ASCII)
_PRIMITIVES = frozenset(
    {
        "bool",
        "byte",
        "char",
        "float32",
        "float64",
        "int8",
        "uint8",
        "int16",
        "uint16",
        "int32",
        "uint32",
        "int64",
        "uint64",
        "string",
    }
)
_ROS_NAME = r"[a-zA-Z][a-zA-Z0-9_]*"
_TYPE_2 = re.compile(rf"^({_ROS_NAME})/({_ROS_NAME})$")
_TYPE_3 = re.compile(rf"^({_ROS_NAME})/({_ROS_NAME})/({_ROS_NAME})$")
_MAX_DEPTH = 50


class DefinitionNotFound(MrrError):
    """No ``.msg`` nor ``.idl`` file for a type in any package share directory."""

    def __init__(self, type_name: str, looked_in: list[str]) -> None:
        self.type_name = type_name
        self.looked_in = looked_in
        super().__init__(
            f"no message definition for '{type_name}' (looked for {', '.join(looked_in)}); "
            "is its interface package built and sourced?"
        )


def _ament_share(package: str) -> Path:
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

    try:
        return Path(get_package_share_directory(package))
    except (PackageNotFoundError, ValueError) as exc:
        raise FileNotFoundError(package) from exc


@dataclass
class MessageDefinitionSource:
    """Builds rosbag2's concatenated schema text from the installed interface files.

    Args:
        find_share: package name -> its share directory; raises ``FileNotFoundError`` for an
            unknown package. Defaults to the ament index (what rosbag2 uses).
    """

    find_share: Callable[[str], Path] = _ament_share
    _cache: dict[tuple[str, str], tuple[str, list[str]]] = field(default_factory=dict)

    def _split(self, type_name: str) -> tuple[str, str, str]:
        if m := _TYPE_2.match(type_name):
            return m.group(1), "msg", m.group(2)
        if m := _TYPE_3.match(type_name):
            return m.group(1), m.group(2), m.group(3)
        raise ValueError(f"invalid type name '{type_name}'")

    def _load(self, type_name: str, fmt: str) -> tuple[str, list[str]]:
        """Text of a definition file and its dependencies (sorted, as a std::set iterates)."""
        key = (type_name, fmt)
        if key in self._cache:
            return self._cache[key]
        package, namespace, name = self._split(type_name)
        try:
            path = self.find_share(package) / namespace / f"{name}.{fmt}"
            text = path.read_bytes().decode("utf-8")
        except FileNotFoundError:
            raise _Missing(type_name) from None
        if fmt == "msg":
            deps = set()
            for m in _MSG_FIELD_TYPE.finditer(text):
                token = m.group(1)
                if token in _PRIMITIVES:
                    continue
                deps.add(token if "/" in token else f"{package}/{token}")
        else:
            deps = {m.group(1) for m in _IDL_INCLUDE.finditer(text)}
        result = (text, sorted(deps))
        self._cache[key] = result
        return result

    def full_text(self, type_name: str) -> tuple[str, str]:
        """Schema encoding and concatenated definition of ``type_name`` (``pkg/msg/Type``).

        Returns:
            ``("ros2msg", text)`` or, when the type has no ``.msg`` file, ``("ros2idl", text)``.

        Raises:
            DefinitionNotFound: neither file exists for the type or one of its dependencies.
        """
        try:
            return "ros2msg", self._append(type_name, "msg", "MSG", set(), _MAX_DEPTH)
        except _Missing:
            pass  # like rosbag2: any missing .msg -> the whole definition from the .idl files
        try:
            text = self._append(type_name, "idl", "IDL", set(), _MAX_DEPTH)
        except _Missing as missing:
            raise DefinitionNotFound(missing.type_name, [".msg", ".idl"]) from None
        return "ros2idl", f"{_SEPARATOR}IDL: {type_name}\n{text}"

    def _append(self, name: str, fmt: str, tag: str, seen: set[str], depth: int) -> str:
        """rosbag2's ``append_recursive``: a definition, then each unseen dependency's."""
        if depth <= 0:
            raise ValueError(f"max recursion depth resolving {name}")
        text, deps = self._load(name, fmt)
        parts = [text]
        for dep in deps:
            if dep not in seen:
                seen.add(dep)
                parts.append(f"\n{_SEPARATOR}{tag}: {dep}\n")
                parts.append(self._append(dep, fmt, tag, seen, depth - 1))
        return "".join(parts)


class _Missing(Exception):
    def __init__(self, type_name: str) -> None:
        self.type_name = type_name
        super().__init__(type_name)


# ---------------------------------------------------------------------------------------------
# QoS


@dataclass(frozen=True)
class QosProfile:
    """A QoS profile as rosbag2 stores it (policy names as rmw's ``*_to_str`` spells them).

    Attributes:
        history: ``keep_last``, ``keep_all``, ``system_default`` or ``unknown`` (what discovery
            reports for a remote publisher: DDS does not propagate history).
        depth: history depth (0 when unknown).
        reliability: ``reliable``, ``best_effort``, ``system_default``, ``best_available``,
            ``unknown``.
        durability: ``volatile``, ``transient_local``, ``system_default``, ``best_available``,
            ``unknown``.
        deadline_ns: deadline period, ns (INFINITE_NS for none).
        lifespan_ns: message lifespan, ns.
        liveliness: ``automatic``, ``manual_by_topic``, ``system_default``, ``best_available``,
            ``unknown``.
        liveliness_lease_ns: liveliness lease duration, ns.
        avoid_ros_namespace_conventions: the rmw flag of that name.
    """

    history: str = "keep_last"
    depth: int = 10
    reliability: str = "reliable"
    durability: str = "volatile"
    deadline_ns: int = INFINITE_NS
    lifespan_ns: int = INFINITE_NS
    liveliness: str = "automatic"
    liveliness_lease_ns: int = INFINITE_NS
    avoid_ros_namespace_conventions: bool = False

    def to_v9(self) -> dict[str, Any]:
        """The version-9 YAML mapping of this profile, keys in rosbag2's order."""

        def rmw_time(ns: int) -> dict[str, int]:
            return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}

        return {
            "history": self.history,
            "depth": self.depth,
            "reliability": self.reliability,
            "durability": self.durability,
            "deadline": rmw_time(self.deadline_ns),
            "lifespan": rmw_time(self.lifespan_ns),
            "liveliness": self.liveliness,
            "liveliness_lease_duration": rmw_time(self.liveliness_lease_ns),
            "avoid_ros_namespace_conventions": self.avoid_ros_namespace_conventions,
        }

    @classmethod
    def from_v9(cls, item: dict[str, Any]) -> QosProfile:
        """Inverse of :meth:`to_v9` (also accepts the integer enums of versions <= 8)."""
        histories = {0: "system_default", 1: "keep_last", 2: "keep_all", 3: "unknown"}
        reliabilities = {0: "system_default", 1: "reliable", 2: "best_effort", 3: "unknown"}
        durabilities = {0: "system_default", 1: "transient_local", 2: "volatile", 3: "unknown"}
        livelinesses = {0: "system_default", 1: "automatic", 3: "manual_by_topic", 4: "unknown"}

        def name(value: Any, table: dict[int, str]) -> str:
            return table.get(value, "unknown") if isinstance(value, int) else str(value)

        def ns(t: dict[str, int]) -> int:
            return int(t["sec"]) * 1_000_000_000 + int(t["nsec"])

        return cls(
            history=name(item["history"], histories),
            depth=int(item["depth"]),
            reliability=name(item["reliability"], reliabilities),
            durability=name(item["durability"], durabilities),
            deadline_ns=ns(item["deadline"]),
            lifespan_ns=ns(item["lifespan"]),
            liveliness=name(item["liveliness"], livelinesses),
            liveliness_lease_ns=ns(item["liveliness_lease_duration"]),
            avoid_ros_namespace_conventions=bool(item["avoid_ros_namespace_conventions"]),
        )


def adapt_request_to_offers(offers: Sequence[QosProfile], depth: int) -> QosProfile:
    """The subscription QoS rosbag2 requests for a topic with these publisher offers.

    Reliable only if every publisher offers reliable (a reliable request does not match a
    best-effort offer), transient-local only if every publisher offers it; deadline and liveliness
    left unspecified so that every publisher matches. History is ours: keep-last ``depth``.
    """
    reliable = bool(offers) and all(o.reliability == "reliable" for o in offers)
    latched = bool(offers) and all(o.durability == "transient_local" for o in offers)
    return QosProfile(
        history="keep_last",
        depth=depth,
        reliability="reliable" if reliable else "best_effort",
        durability="transient_local" if latched else "volatile",
    )


class _Rosbag2Dumper(yaml.SafeDumper):
    """Block style with sequences indented under their key, as yaml-cpp's emitter writes."""

    def increase_indent(self, flow: bool = False, indentless: bool = False) -> None:
        super().increase_indent(flow, False)


def _dump(data: Any) -> str:
    return yaml.dump(
        data,
        Dumper=_Rosbag2Dumper,
        sort_keys=False,
        default_flow_style=False,
        allow_unicode=True,
        width=1 << 16,
    )


def serialize_qos_profiles(profiles: Iterable[QosProfile]) -> str:
    """The ``offered_qos_profiles`` channel-metadata string (YAML sequence, no final newline)."""
    items = [p.to_v9() for p in profiles]
    return _dump(items).rstrip("\n") if items else ""


def parse_qos_profiles(text: str | list[dict[str, Any]]) -> list[QosProfile]:
    """Parse channel metadata or metadata.yaml ``offered_qos_profiles`` (string or sequence)."""
    items = yaml.safe_load(text) if isinstance(text, str) else text
    return [QosProfile.from_v9(item) for item in items or []]


# ---------------------------------------------------------------------------------------------
# metadata.yaml


@dataclass
class TopicRecord:
    """One topic of a bag: what metadata.yaml's ``topics_with_message_count`` lists."""

    name: str
    type: str
    offered_qos_profiles: list[QosProfile]
    type_description_hash: str = ""
    serialization_format: str = "cdr"
    message_count: int = 0


@dataclass
class FileRecord:
    """One storage file of a bag (``files`` entry): name relative to the bag directory."""

    path: str
    starting_time_ns: int = 0
    duration_ns: int = 0
    message_count: int = 0


@dataclass
class BagMetadata:
    """rosbag2's ``BagMetadata`` (version 9): the content of metadata.yaml."""

    topics: list[TopicRecord]
    files: list[FileRecord]
    starting_time_ns: int = 0
    duration_ns: int = 0
    message_count: int = 0
    ros_distro: str = "jazzy"
    custom_data: dict[str, str] = field(default_factory=dict)
    storage_identifier: str = "mcap"
    compression_format: str = ""
    compression_mode: str = ""

    def to_dict(self) -> dict[str, Any]:
        """The mapping rosbag2's YAML encoder produces (keys in its order)."""

        def time(ns: int) -> dict[str, int]:
            return {"nanoseconds_since_epoch": ns}

        return {
            "version": METADATA_VERSION,
            "storage_identifier": self.storage_identifier,
            "duration": {"nanoseconds": self.duration_ns},
            "starting_time": time(self.starting_time_ns),
            "message_count": self.message_count,
            "topics_with_message_count": [
                {
                    "topic_metadata": {
                        "name": t.name,
                        "type": t.type,
                        "serialization_format": t.serialization_format,
                        "offered_qos_profiles": [q.to_v9() for q in t.offered_qos_profiles],
                        "type_description_hash": t.type_description_hash,
                    },
                    "message_count": t.message_count,
                }
                for t in self.topics
            ],
            "compression_format": self.compression_format,
            "compression_mode": self.compression_mode,
            "relative_file_paths": [f.path for f in self.files],
            "files": [
                {
                    "path": f.path,
                    "starting_time": time(f.starting_time_ns),
                    "duration": {"nanoseconds": f.duration_ns},
                    "message_count": f.message_count,
                }
                for f in self.files
            ],
            "custom_data": dict(self.custom_data) or None,
            "ros_distro": self.ros_distro,
        }

    def serialized(self) -> str:
        """The MCAP ``rosbag2`` metadata record's ``serialized_metadata`` value."""
        return _dump(self.to_dict()).rstrip("\n")

    def metadata_yaml(self) -> str:
        """The text of metadata.yaml."""
        return _dump({"rosbag2_bagfile_information": self.to_dict()})

    @classmethod
    def from_yaml(cls, text: str) -> BagMetadata:
        """Parse metadata.yaml text (version 9, or older versions with the fields they have).

        Raises:
            MrrError: the text is not a rosbag2 metadata file.
        """
        try:
            info = yaml.safe_load(text)["rosbag2_bagfile_information"]
            topics = [
                TopicRecord(
                    name=t["topic_metadata"]["name"],
                    type=t["topic_metadata"]["type"],
                    serialization_format=t["topic_metadata"]["serialization_format"],
                    offered_qos_profiles=parse_qos_profiles(
                        t["topic_metadata"].get("offered_qos_profiles") or []
                    ),
                    type_description_hash=t["topic_metadata"].get("type_description_hash", ""),
                    message_count=int(t["message_count"]),
                )
                for t in info["topics_with_message_count"] or []
            ]
            files = [
                FileRecord(
                    path=f["path"],
                    starting_time_ns=int(f["starting_time"]["nanoseconds_since_epoch"]),
                    duration_ns=int(f["duration"]["nanoseconds"]),
                    message_count=int(f["message_count"]),
                )
                for f in info.get("files") or []
            ] or [FileRecord(path=p) for p in info["relative_file_paths"]]
            return cls(
                topics=topics,
                files=files,
                starting_time_ns=int(info["starting_time"]["nanoseconds_since_epoch"]),
                duration_ns=int(info["duration"]["nanoseconds"]),
                message_count=int(info["message_count"]),
                ros_distro=info.get("ros_distro", ""),
                custom_data=info.get("custom_data") or {},
                storage_identifier=info["storage_identifier"],
                compression_format=info.get("compression_format", ""),
                compression_mode=info.get("compression_mode", ""),
            )
        except (KeyError, TypeError, ValueError, yaml.YAMLError) as exc:
            raise MrrError(f"not a rosbag2 metadata.yaml: {exc!r}") from exc
