"""Put the link transforms into a finished bag, as foxglove.FrameTransforms. No rclpy.

``tf2_msgs`` has no wheel here, so the graph publishes no ``/tf``. A bag gets the transforms
afterwards, from what it recorded: for every ``/joint_states`` message the link transforms of
the URDF in ``/robot_description`` (:class:`mrr_bringup.frames.LinkTransforms`), the cart
(``/sim/cart_pose``: ``world -> cart``, the mobile base; ``cart -> mrr_base`` is static) and the
door (``/sim/door``: ``world -> door``), each stamped with the log time of the message it
comes from. They go on two channels of schema ``foxglove.FrameTransforms`` (protobuf, the
schema the Foxglove SDK ships; Foxglove and ``mcap-protobuf-support`` read it):

* ``/mrr/tf``: the moving transforms;
* ``/mrr/tf_static``: the URDF's fixed joints, once, at the bag's first message.

Not ``/tf``: on a full ROS install ``ros2 bag play`` must not put a foreign type on the topic
the real ``tf2_msgs`` uses. The file is rewritten through a temporary one and replaced whole, with
every record it had (schemas, channels and their metadata, messages, the ``rosbag2`` metadata
record) and a full summary; ``metadata.yaml`` is rebuilt from the files.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from mrr_bringup import foxglove_bridge as fb
from mrr_bringup.frames import (
    DescriptionError,
    LinkTransforms,
    Transform,
    door_transform,
)
from mrr_bringup.recorder import BagError, bag_files, is_finalised

TOPICS = ("/joint_states", "/sim/cart_pose", "/sim/door", "/robot_description")


@dataclass
class FramesAdded:
    """What :func:`add_frames` wrote to a bag file."""

    path: Path
    moving: int = 0
    static: int = 0
    skipped: str = ""


def _transforms_of(path: Path) -> tuple[list[tuple[int, list[Transform]]], list[Transform], int]:
    """(log time, transforms) per source message, the static transforms, the first log time."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    urdf = ""
    moving: list[tuple[int, list[Transform]]] = []
    with path.open("rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        start = summary.statistics.message_start_time if summary and summary.statistics else 0
        for _s, _c, _m, msg in reader.iter_decoded_messages(topics=["/robot_description"]):
            urdf = msg.data
            break
        if not urdf:
            raise DescriptionError("no /robot_description in the bag")
        links = LinkTransforms(urdf)
        topics = ["/joint_states", "/sim/cart_pose", "/sim/door"]
        for _s, channel, message, msg in reader.iter_decoded_messages(topics=topics):
            if channel.topic == "/joint_states":
                try:
                    positions = links.positions_from(msg.name, msg.position)
                except DescriptionError:
                    continue  # a malformed joint state gives no transforms
                moving.append((message.log_time, links.moving(positions)))
            elif channel.topic == "/sim/cart_pose":
                p, o = msg.pose.position, msg.pose.orientation
                try:
                    cart = links.base_transform((p.x, p.y, p.z), (o.x, o.y, o.z, o.w))
                except DescriptionError:
                    continue
                moving.append((message.log_time, [cart]))
            else:
                moving.append((message.log_time, [door_transform(msg.angle)]))
    return moving, links.static(), start


def add_frames(path: Path) -> FramesAdded:
    """Rewrite one finalised MCAP file with the ``/mrr/tf`` channels added.

    A file that has them already is left as it is.

    Raises:
        BagError: the file is not finalised.
    """
    from foxglove import messages as fm
    from mcap.reader import make_reader
    from mcap.writer import CompressionType, Writer

    path = Path(path)
    if not is_finalised(path):
        raise BagError(f"'{path}' was not finalised; run `mrr bag-info --recover` first")
    out = FramesAdded(path)
    with path.open("rb") as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None
    if any(c.topic == fb.TF_TOPIC for c in summary.channels.values()):
        out.skipped = f"{fb.TF_TOPIC} already in the bag"
        return out
    try:
        moving, static, start = _transforms_of(path)
    except DescriptionError as exc:
        out.skipped = str(exc)
        return out
    schema = fm.FrameTransforms.get_schema()
    tmp = path.with_suffix(".mcap.frames-tmp")
    with path.open("rb") as src, tmp.open("wb") as dst:
        reader = make_reader(src)
        header = reader.get_header()
        writer = Writer(dst, compression=CompressionType.NONE)
        writer.start(profile=header.profile, library=header.library)
        schema_ids: dict[int, int] = {}
        channel_ids: dict[int, int] = {}
        for sid, s in sorted(summary.schemas.items()):
            schema_ids[sid] = writer.register_schema(s.name, s.encoding, s.data)
        for cid, c in sorted(summary.channels.items()):
            channel_ids[cid] = writer.register_channel(
                c.topic, c.message_encoding, schema_ids.get(c.schema_id, 0), c.metadata
            )
        tf_schema = writer.register_schema(schema.name, schema.encoding, schema.data)
        tf_channel = writer.register_channel(fb.TF_TOPIC, "protobuf", tf_schema)
        static_channel = writer.register_channel(fb.TF_STATIC_TOPIC, "protobuf", tf_schema)
        writer.add_message(
            static_channel, start, fb.frame_transforms(static, start).encode(), start, 0
        )
        out.static = len(static)
        pending = iter(moving)
        nxt = next(pending, None)
        sequence = 0
        for _s, channel, message in reader.iter_messages(log_time_order=True):
            while nxt is not None and nxt[0] <= message.log_time:
                sequence += 1
                writer.add_message(
                    tf_channel, nxt[0], fb.frame_transforms(nxt[1], nxt[0]).encode(), nxt[0],
                    sequence,
                )  # fmt: skip
                out.moving += 1
                nxt = next(pending, None)
            writer.add_message(
                channel_ids[channel.id],
                message.log_time,
                message.data,
                message.publish_time,
                message.sequence,
            )
        while nxt is not None:
            sequence += 1
            writer.add_message(
                tf_channel, nxt[0], fb.frame_transforms(nxt[1], nxt[0]).encode(), nxt[0], sequence
            )
            out.moving += 1
            nxt = next(pending, None)
        for record in reader.iter_metadata():
            writer.add_metadata(record.name, record.metadata)
        for attachment in reader.iter_attachments():
            writer.add_attachment(
                attachment.create_time,
                attachment.log_time,
                attachment.name,
                attachment.media_type,
                attachment.data,
            )
        writer.finish()
    os.replace(tmp, path)
    return out


def add_frames_to_bag(bag: Path) -> list[FramesAdded]:
    """:func:`add_frames` on every file of a bag directory (or one file); metadata.yaml rebuilt.

    metadata.yaml keeps its ``custom_data`` (the recorder's loss report).

    Raises:
        BagError: not a bag, or a file not finalised.
    """
    bag = Path(bag)
    files = bag_files(bag) if bag.is_dir() else [bag]
    if not files:
        raise BagError(f"'{bag}' is not a bag directory or .mcap file")
    results = [add_frames(f) for f in files]
    if bag.is_dir() and (bag / "metadata.yaml").exists():
        from mrr_bringup.recorder import _previous_custom_data, metadata_from_files

        metadata = metadata_from_files(bag, files)
        metadata.custom_data = _previous_custom_data(bag / "metadata.yaml")
        (bag / "metadata.yaml").write_text(metadata.metadata_yaml(), encoding="utf-8")
    return results
