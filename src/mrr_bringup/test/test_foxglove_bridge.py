"""What the live view sends (mrr_bringup.foxglove_bridge), decoded as a viewer decodes it."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
from foxglove import messages as fm
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from mrr_bringup.frames import Transform

from mrr_bringup import foxglove_bridge as fb


def _decoder(schema_cls, name: str):
    """A protobuf class for ``name`` from the FileDescriptorSet the SDK advertises."""
    files = descriptor_pb2.FileDescriptorSet.FromString(schema_cls.get_schema().data)
    pool = descriptor_pool.DescriptorPool()
    for f in files.file:
        pool.Add(f)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(name))


def test_frame_transforms_decode_with_their_advertised_schema() -> None:
    tr = Transform("cart", "waist_link", (0.0, 0.0, 0.17), (0.0, 0.0, 0.6, 0.8))
    stamp = 1_800_000_001_250_000_000
    data = fb.frame_transforms([tr], stamp).encode()
    decoded = _decoder(fm.FrameTransforms, "foxglove.FrameTransforms").FromString(data)
    (t,) = decoded.transforms
    assert (t.parent_frame_id, t.child_frame_id) == ("cart", "waist_link")
    assert (t.timestamp.seconds, t.timestamp.nanos) == (1_800_000_001, 250_000_000)
    assert (t.translation.z, t.rotation.z, t.rotation.w) == (0.17, 0.6, 0.8)


def test_rotation_from_x_turns_x_onto_the_direction(rng) -> None:
    import pinocchio as pin

    for d in [*rng.normal(size=(50, 3)), (-1.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, -2.0)]:
        x, y, z, w = fb.rotation_from_x(d)
        R = pin.Quaternion(w, x, y, z).toRotationMatrix()
        np.testing.assert_allclose(R[:, 0], np.asarray(d) / np.linalg.norm(d), atol=1e-9)
    with pytest.raises(ValueError, match="no length"):
        fb.rotation_from_x((0.0, 0.0, 0.0))


def test_the_wrench_arrow_points_along_the_force_scaled() -> None:
    update = fb.wrench_arrow((0.0, -30.0, 0.0), "tool", 5, scale=0.01)
    decoded = _decoder(fm.SceneUpdate, "foxglove.SceneUpdate").FromString(update.encode())
    (entity,) = decoded.entities
    (arrow,) = entity.arrows
    assert entity.frame_id == "tool" and entity.frame_locked
    assert math.isclose(arrow.shaft_length + arrow.head_length, 0.30)
    o = arrow.pose.orientation  # +x turned onto -y: a quarter turn about -z
    assert math.isclose(o.z, -math.sqrt(0.5)) and math.isclose(o.w, math.sqrt(0.5))
    empty = _decoder(fm.SceneUpdate, "foxglove.SceneUpdate").FromString(
        fb.wrench_arrow((0.0, 0.0, 0.0), "tool", 5).encode()
    )
    assert len(empty.entities[0].arrows) == 0  # no force, no arrow


def test_knob_force_along_and_across_the_pull() -> None:
    f = fb.knob_force((3.0, -20.0, 4.0), 1.5, math.radians(12.0))
    assert f["along_pull_n"] == 20.0 and f["internal_n"] == 5.0
    assert math.isclose(f["magnitude_n"], math.sqrt(425.0))
    assert math.isclose(f["door_angle_deg"], 12.0)


def test_the_mode_table_comes_from_the_nodes_diagnostics() -> None:
    table = fb.ModeTable()
    table.add("waist")
    table.add("shoulder")
    assert table.message()["modes"][1]["mode"] == "-"
    statuses = [
        ("mrr/shoulder: joint driver", {"mode": "PASSIVE", "fault_code": "3"}),
        ("/mrr/wrist: DAUJ wrist", {"mode": "torque"}),
        ("mrr/supervisor: control cycle", {"stage": "pull"}),  # no mode: not a row
        ("mrr/waist: joint driver", {"mode": "POSITION"}),
    ]
    assert table.take_diagnostics(statuses) and not table.take_diagnostics(statuses)
    rows = table.message()["modes"]
    assert [(r["module"], r["mode"]) for r in rows] == [
        ("waist", "POSITION"), ("shoulder", "PASSIVE"), ("wrist", "TORQUE")
    ]  # fmt: skip
    assert rows[1]["fault"] == "code 3" and rows[0]["fault"] == ""
    assert table.take_diagnostics([("mrr/waist: joint driver", {"mode": "TORQUE"})])


@pytest.mark.parametrize(
    ("payload", "expected"),
    [
        (b'{"mode": "passive", "passive_strategy": "model"}', (3, "model", 0)),
        (b'{"mode": "POSITION"}', (1, "", 0)),
        (b'{"mode": 2, "motion_trend": -1}', (2, "", -1)),
    ],
)
def test_set_mode_requests_are_parsed(payload: bytes, expected) -> None:
    assert fb.parse_set_mode(payload) == expected


@pytest.mark.parametrize(
    ("payload", "reason"),
    [
        (b"{not json", "not JSON"),
        (b"[1]", "JSON object"),
        (b'{"mode": "fly"}', "unknown mode 'fly'"),
        (b'{"mode": true}', "unknown mode True"),
        (b'{"mode": "passive", "passive_strategy": "magic"}', "unknown passive_strategy"),
        (b'{"mode": "passive", "motion_trend": 5}', "motion_trend"),
    ],
)
def test_bad_set_mode_requests_are_refused_with_the_reason(payload: bytes, reason: str) -> None:
    with pytest.raises(fb.RequestError, match=reason):
        fb.parse_set_mode(payload)


def test_replies_and_schemas_are_json() -> None:
    assert json.loads(fb.set_mode_reply(False, "no")) == {"success": False, "message": "no"}
    assert json.loads(fb.json_schema_bytes(fb.SET_MODE_REQUEST_SCHEMA))["required"] == ["mode"]


def test_the_shipped_layout_is_the_generated_one_and_names_the_views_topics() -> None:
    from mrr_bringup.foxglove_layout import layout_json

    shipped = (Path(__file__).resolve().parents[3] / "doc" / "foxglove_layout.json").read_text()
    assert shipped == layout_json()  # regenerate: python -m mrr_bringup.foxglove_layout
    text = json.dumps(json.loads(shipped))
    panels = re.findall(r'"panelType": "(\w+)"', text)
    assert {"ThreeDee", "Plot", "Table"} <= set(panels) and panels.count("Plot") == 2
    for topic in ("/robot_description", "/sim/door.angle", fb.KNOB_FORCE_TOPIC, fb.MODES_TOPIC):
        assert topic in text
