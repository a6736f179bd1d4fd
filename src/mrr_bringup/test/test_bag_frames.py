"""Link transforms added to a bag (mrr_bringup.bag_frames), read back with the mcap reader."""

from __future__ import annotations

from pathlib import Path

import mrr_description
import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory as ProtobufDecoder
from mcap_ros2.decoder import DecoderFactory as Ros2Decoder
from mrr_bringup.bag_frames import add_frames_to_bag
from mrr_bringup.frames import Transform, chain
from mrr_bringup.recorder import BagError, metadata_from_files
from mrr_bringup.rosbag2_schema import BagMetadata
from mrr_supervisor.model import ArmModel


def _summary(path: Path):
    with path.open("rb") as f:
        return make_reader(f).get_summary()


def _transforms(msg) -> list[Transform]:
    return [
        Transform(
            t.parent_frame_id,
            t.child_frame_id,
            (t.translation.x, t.translation.y, t.translation.z),
            (t.rotation.x, t.rotation.y, t.rotation.z, t.rotation.w),
        )
        for t in msg.transforms
    ]


def test_the_bag_keeps_everything_and_gains_decodable_transforms(arm_bag: Path, arm_positions):
    (mcap_file,) = sorted(arm_bag.glob("*.mcap"))
    before = _summary(mcap_file)
    counts_before = {
        c.topic: before.statistics.channel_message_counts[i] for i, c in before.channels.items()
    }
    (added,) = add_frames_to_bag(arm_bag)
    assert added.skipped == "" and added.static == 7
    after = _summary(mcap_file)
    counts = {
        c.topic: after.statistics.channel_message_counts[i] for i, c in after.channels.items()
    }
    # every recorded topic is still there with all its messages; the summary is complete
    assert {k: counts[k] for k in counts_before} == counts_before
    joint_states, cart, door = (
        counts["/joint_states"],
        counts["/sim/cart_pose"],
        counts["/sim/door"],
    )
    assert counts["/mrr/tf"] == joint_states + cart + door and counts["/mrr/tf_static"] == 1
    assert after.chunk_indexes and after.statistics.message_count == sum(counts.values())
    # metadata.yaml says the same as the file
    meta = BagMetadata.from_yaml((arm_bag / "metadata.yaml").read_text())
    assert {t.name: t.message_count for t in meta.topics} == counts
    assert meta == metadata_from_files(arm_bag, [mcap_file])

    urdf = mrr_description.get_assembly("thesis_arm").urdf()
    model = ArmModel(urdf)
    latest: dict[str, Transform] = {}
    checked = 0
    with mcap_file.open("rb") as f:
        reader = make_reader(f, decoder_factories=[ProtobufDecoder(), Ros2Decoder()])
        for schema, channel, message, msg in reader.iter_decoded_messages(
            topics=["/mrr/tf", "/mrr/tf_static", "/joint_states"], log_time_order=True
        ):
            if channel.topic == "/joint_states":
                if latest.get("waist_link") is None:
                    continue
                # the transforms of this joint state came with its log time, just before it
                tree = list(latest.values())
                q = np.array(
                    [dict(zip(msg.name, msg.position, strict=True))[n] for n in model.joint_names]
                )
                np.testing.assert_allclose(
                    chain(tree, "mrr_base", "tool"), model.tool_pose(q), atol=1e-9
                )
                checked += 1
                continue
            assert schema.name == "foxglove.FrameTransforms" and schema.encoding == "protobuf"
            for t in _transforms(msg):
                assert (
                    msg.transforms[0].timestamp.seconds * 10**9 + msg.transforms[0].timestamp.nanos
                    == message.log_time
                )
                latest[t.child] = t
    assert checked == joint_states  # every joint state had its transforms before it
    # the cart and the door are in the world
    pose = chain(list(latest.values()), "world", "mrr_base")
    assert np.isclose(pose[0, 3], 1.3, atol=1e-3) and np.isclose(pose[1, 3], 0.5)
    assert {"world", "door", "mrr_base", "tool"} <= {t.child for t in latest.values()} | {"world"}
    # the cart is the mobile base: world -> cart -> mrr_base, the cart's link on the waist axis
    assert (latest["cart"].parent, latest["mrr_base"].parent) == ("world", "cart")
    np.testing.assert_allclose(
        chain(list(latest.values()), "cart", "mrr_base"), np.eye(4), atol=1e-12
    )


def test_a_second_pass_changes_nothing(arm_bag: Path) -> None:
    add_frames_to_bag(arm_bag)
    (mcap_file,) = sorted(arm_bag.glob("*.mcap"))
    data = mcap_file.read_bytes()
    (again,) = add_frames_to_bag(arm_bag)
    assert "already" in again.skipped and mcap_file.read_bytes() == data


def test_not_a_bag_is_refused(tmp_path: Path) -> None:
    (tmp_path / "empty").mkdir()
    with pytest.raises(BagError, match="not a bag"):
        add_frames_to_bag(tmp_path / "empty")
