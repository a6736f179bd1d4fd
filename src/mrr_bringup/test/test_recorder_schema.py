"""rosbag2's schema text, QoS YAML and metadata.yaml, checked against independent derivations."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from ament_index_python.packages import get_package_share_directory
from hypothesis import given
from hypothesis import strategies as st
from mcap_ros2._dynamic import generate_dynamic
from mrr_bringup.recorder import BagError, TopicSelector, is_hidden_topic
from mrr_bringup.rosbag2_schema import (
    INFINITE_NS,
    BagMetadata,
    FileRecord,
    MessageDefinitionSource,
    QosProfile,
    TopicRecord,
    adapt_request_to_offers,
    parse_qos_profiles,
    serialize_qos_profiles,
)
from rosbags.interfaces import Nodetype
from rosbags.rosbag2.metadata import parse_qos
from rosbags.typesys import Stores, get_types_from_msg

TYPES = [
    "std_msgs/msg/String",
    "sensor_msgs/msg/JointState",
    "geometry_msgs/msg/WrenchStamped",
    "diagnostic_msgs/msg/DiagnosticArray",
    "rcl_interfaces/msg/ParameterEvent",
    "rcl_interfaces/msg/Log",
    "mrr_msgs/msg/ModuleState",
    "mrr_msgs/msg/ModuleCommand",
    "mrr_msgs/msg/DoorState",
]


def _msg_file(type_name: str) -> str:
    pkg, _, name = type_name.replace("/msg/", "/msg/").partition("/msg/")
    if not name:
        pkg, name = type_name.split("/")
    return (Path(get_package_share_directory(pkg)) / "msg" / f"{name}.msg").read_text()


def _deps_by_rosbags(type_name: str) -> list[str]:
    """Non-primitive field types of a .msg, found by rosbags' own msg parser (not a regex)."""
    text = _msg_file(type_name)
    full = type_name if "/msg/" in type_name else type_name.replace("/", "/msg/")
    types = get_types_from_msg(text, full)
    _consts, fields = types[full]
    deps = set()
    for _name, desc in fields:
        node, rest = desc
        if node in (Nodetype.ARRAY, Nodetype.SEQUENCE):
            node, rest = rest[0]
        if node == Nodetype.NAME:
            deps.add(rest.replace("/msg/", "/"))
    return sorted(deps)


def _expected_full_text(root: str) -> str:
    """rosbag2's concatenation rule, walked with rosbags' parser finding the dependencies."""
    seen: set[str] = set()

    def walk(name: str) -> str:
        out = _msg_file(name)
        for dep in _deps_by_rosbags(name):
            if dep not in seen:
                seen.add(dep)
                out += "\n" + "=" * 80 + "\nMSG: " + dep + "\n" + walk(dep)
        return out

    return walk(root)


@pytest.mark.parametrize("type_name", TYPES)
def test_schema_text_is_rosbag2s_concatenation(type_name: str) -> None:
    encoding, text = MessageDefinitionSource().full_text(type_name)
    assert encoding == "ros2msg"
    assert text == _expected_full_text(type_name)
    # and mcap_ros2's decoder (what Foxglove-style readers use) parses every section of it
    parsed = generate_dynamic(type_name, text)
    assert type_name in parsed


@pytest.mark.parametrize("type_name", [t for t in TYPES if not t.startswith("mrr_msgs")])
def test_schema_text_parses_to_rosbags_jazzy_definitions(type_name: str) -> None:
    """Each section, parsed by rosbags, gives the field layout rosbags ships for Jazzy."""
    from rosbags.typesys import get_typestore

    jazzy = get_typestore(Stores.ROS2_JAZZY)
    _, text = MessageDefinitionSource().full_text(type_name)
    sections = text.split("\n" + "=" * 80 + "\n")
    names = [type_name] + [s.split("\n", 1)[0].removeprefix("MSG: ") for s in sections[1:]]
    bodies = [sections[0]] + [s.split("\n", 1)[1] for s in sections[1:]]
    for name, body in zip(names, bodies, strict=True):
        full = name if "/msg/" in name else name.replace("/", "/msg/")
        parsed = get_types_from_msg(body, full)[full]
        assert parsed[1] == jazzy.fielddefs[full][1], name


def test_unknown_type_is_a_clear_error() -> None:
    from mrr_bringup.rosbag2_schema import DefinitionNotFound

    with pytest.raises(DefinitionNotFound, match="no_such_pkg/msg/Nope"):
        MessageDefinitionSource().full_text("no_such_pkg/msg/Nope")


def test_idl_fallback_when_no_msg_file(tmp_path: Path) -> None:
    share = tmp_path / "pkg_a"
    (share / "msg").mkdir(parents=True)
    (share / "msg" / "Only.idl").write_text(
        '#include "pkg_a/msg/Dep.idl"\nmodule pkg_a { module msg { struct Only { Dep d; }; }; };\n'
    )
    (share / "msg" / "Dep.idl").write_text(
        "module pkg_a { module msg { struct Dep { long x; }; };};\n"
    )

    def find(pkg: str) -> Path:
        if pkg != "pkg_a":
            raise FileNotFoundError(pkg)
        return share

    encoding, text = MessageDefinitionSource(find_share=find).full_text("pkg_a/msg/Only")
    assert encoding == "ros2idl"
    sep = "=" * 80
    only = (share / "msg" / "Only.idl").read_text()
    dep = (share / "msg" / "Dep.idl").read_text()
    assert text == f"{sep}\nIDL: pkg_a/msg/Only\n{only}\n{sep}\nIDL: pkg_a/msg/Dep\n{dep}"


_POLICY = {
    "history": ["keep_last", "keep_all", "system_default", "unknown"],
    "reliability": ["reliable", "best_effort", "system_default", "best_available", "unknown"],
    "durability": ["volatile", "transient_local", "system_default", "best_available", "unknown"],
    "liveliness": ["automatic", "manual_by_topic", "system_default", "best_available", "unknown"],
}
_ns = st.one_of(st.just(INFINITE_NS), st.integers(0, 10**12))
qos_profiles = st.builds(
    QosProfile,
    history=st.sampled_from(_POLICY["history"]),
    depth=st.integers(0, 10000),
    reliability=st.sampled_from(_POLICY["reliability"]),
    durability=st.sampled_from(_POLICY["durability"]),
    deadline_ns=_ns,
    lifespan_ns=_ns,
    liveliness=st.sampled_from(_POLICY["liveliness"]),
    liveliness_lease_ns=_ns,
    avoid_ros_namespace_conventions=st.booleans(),
)


@given(st.lists(qos_profiles, min_size=1, max_size=3))
def test_qos_yaml_round_trips_and_rosbags_reads_it(profiles: list[QosProfile]) -> None:
    text = serialize_qos_profiles(profiles)
    assert parse_qos_profiles(text) == profiles
    theirs = parse_qos(text)
    for ours, qos in zip(profiles, theirs, strict=True):
        assert qos.depth == ours.depth
        assert qos.deadline.sec * 10**9 + qos.deadline.nsec == ours.deadline_ns
        assert qos.liveliness_lease_duration.nsec == ours.liveliness_lease_ns % 10**9
        assert qos.avoid_ros_namespace_conventions == ours.avoid_ros_namespace_conventions
        if ours.reliability in ("reliable", "best_effort"):
            assert qos.reliability.name.lower() == ours.reliability
        if ours.durability in ("volatile", "transient_local"):
            assert qos.durability.name.lower() == ours.durability


def test_infinite_durations_are_rmw_duration_infinite() -> None:
    item = yaml.safe_load(serialize_qos_profiles([QosProfile()]))[0]
    assert item["deadline"] == {"sec": 9223372036, "nsec": 854775807}
    assert item["history"] == "keep_last"
    assert list(item) == [
        "history",
        "depth",
        "reliability",
        "durability",
        "deadline",
        "lifespan",
        "liveliness",
        "liveliness_lease_duration",
        "avoid_ros_namespace_conventions",
    ]


def test_request_adapts_to_offers_like_rosbag2() -> None:
    rel = QosProfile(reliability="reliable", durability="transient_local")
    be = QosProfile(reliability="best_effort", durability="volatile")
    assert adapt_request_to_offers([rel, rel], 50).reliability == "reliable"
    assert adapt_request_to_offers([rel, rel], 50).durability == "transient_local"
    mixed = adapt_request_to_offers([rel, be], 50)
    assert (mixed.reliability, mixed.durability, mixed.depth) == ("best_effort", "volatile", 50)


def test_metadata_yaml_round_trip_and_layout() -> None:
    meta = BagMetadata(
        topics=[TopicRecord("/a", "std_msgs/msg/String", [QosProfile()], "RIHS01_00", "cdr", 3)],
        files=[FileRecord("b_0.mcap", 5, 7, 3)],
        starting_time_ns=5,
        duration_ns=7,
        message_count=3,
        custom_data={"k": "v"},
    )
    text = meta.metadata_yaml()
    info = yaml.safe_load(text)["rosbag2_bagfile_information"]
    assert info["version"] == 9
    assert info["relative_file_paths"] == ["b_0.mcap"]
    assert (
        info["topics_with_message_count"][0]["topic_metadata"]["offered_qos_profiles"][0][
            "reliability"
        ]
        == "reliable"
    )
    assert BagMetadata.from_yaml(text) == meta


def test_topic_selection() -> None:
    sel = TopicSelector(topics=("/a", "/_hidden_but_named"), regex=r"/mrr/\w+/state")
    assert sel.matches("/a") and sel.matches("/_hidden_but_named")
    assert sel.matches("/mrr/shoulder/state") and not sel.matches("/mrr/shoulder/state2")
    assert not sel.matches("/b")
    everything = TopicSelector(all_topics=True, exclude_regex="/rosout")
    assert everything.matches("/joint_states") and not everything.matches("/rosout")
    assert not everything.matches("/x/_action/status")
    assert is_hidden_topic("/x/_action/status") and not is_hidden_topic("/x/action")
    with pytest.raises(BagError, match="nothing to record"):
        TopicSelector()
    with pytest.raises(BagError, match="invalid topic regex"):
        TopicSelector(regex="(")
