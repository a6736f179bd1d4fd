"""Loss accounting (LossLedger), write errors in BagWriter, and how bag-info shows the loss."""

from __future__ import annotations

import errno
import json
import random
import shutil
from pathlib import Path

import pytest
from mrr_bringup.bag_info import format_summary, summarize
from mrr_bringup.cli import main as mrr_main
from mrr_bringup.recorder import BagWriter, bag_files, is_finalised, recover_bag
from mrr_bringup.recording_loss import (
    LOST_KEY,
    REPORT_KEY,
    LossLedger,
    TopicLoss,
    loss_from_custom_data,
)
from mrr_bringup.rosbag2_schema import BagMetadata, QosProfile
from rclpy.serialization import serialize_message
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Reader as Rosbag2Reader
from std_msgs.msg import String

from mrr_bringup import mcap_file


def _feed(ledger: LossLedger, topic: str, sequences: list[int]) -> None:
    for s in sequences:
        ledger.received(topic, s)


def test_sequence_gaps_count_every_message_not_taken() -> None:
    rng = random.Random(5)
    ledger = LossLedger()
    ledger.topic("/a")
    sent = list(range(1, 2001))
    taken = [s for s in sent if rng.random() > 0.1 or s == 1]  # ~10 % never taken
    _feed(ledger, "/a", taken)
    ((name, account),) = list(ledger.accounts())
    assert name == "/a"
    assert account.received == len(taken)
    assert account.sequence_gaps == sent[-1] - len(taken) == account.queue_overflow
    assert account.lost == 2000 - len(taken) > 150


def test_messages_before_the_first_are_lost_only_if_the_middleware_says_so() -> None:
    missed = {"/late": 0, "/burst": 0}
    ledger = LossLedger(lambda name: missed[name])
    ledger.topic("/late")
    ledger.topic("/burst")
    # a late joiner: 500 messages were sent before the subscription matched, none reported lost
    _feed(ledger, "/late", [501, 502, 503])
    # a burst right after matching: 40 lost in transport (reported), then 3 arrive
    missed["/burst"] = 40
    _feed(ledger, "/burst", [41, 42, 43])
    accounts = dict(ledger.accounts())
    assert accounts["/late"].lost == 0
    assert accounts["/burst"].lost_before_first == 40
    assert (accounts["/burst"].missed, accounts["/burst"].queue_overflow) == (40, 0)
    assert accounts["/burst"].lost == 40
    # reported losses that are also sequence gaps are counted once
    missed["/burst"] = 45
    _feed(ledger, "/burst", [49, 50])
    assert dict(ledger.accounts())["/burst"].lost == 45
    # the report never says more than the sequence allows before the first message
    missed["/late"] = 10_000
    assert dict(ledger.accounts())["/late"].lost == 10_000  # missed is what the middleware said
    ledger2 = LossLedger(lambda name: 10_000)
    ledger2.topic("/x")
    _feed(ledger2, "/x", [7])
    assert dict(ledger2.accounts())["/x"].lost_before_first == 6


def test_a_restarted_publisher_starts_a_new_sequence_and_several_turn_the_check_off() -> None:
    ledger = LossLedger()
    ledger.topic("/t")
    _feed(ledger, "/t", [10, 11, 13])  # one gap
    _feed(ledger, "/t", [1, 2, 3])  # the publisher restarted: no gap, no negative count
    assert dict(ledger.accounts())["/t"].sequence_gaps == 1
    ledger.set_publisher_count("/t", 2)
    _feed(ledger, "/t", [4, 100, 5, 101, 7])  # two interleaved publishers: not counted
    account = dict(ledger.accounts())["/t"]
    assert account.sequence_gaps == 1 and not account.sequence_checked
    ledger.set_publisher_count("/t", 1)
    _feed(ledger, "/t", [200, 203])
    assert dict(ledger.accounts())["/t"].sequence_gaps == 3
    _feed(ledger, "/t", [0, 0])  # no sequence numbers from this middleware: nothing counted
    assert dict(ledger.accounts())["/t"].received == 15


def test_gaps_taken_while_a_second_publisher_matched_are_undone() -> None:
    ledger = LossLedger()
    ledger.topic("/t")
    ledger.set_publisher_count("/t", 1)
    _feed(ledger, "/t", [100, 101, 103])  # one real gap
    mark = ledger.mark("/t")
    _feed(ledger, "/t", [104, 5000, 105])  # a second publisher's 5000 slipped in
    ledger.rollback("/t", mark)
    account = dict(ledger.accounts())["/t"]
    assert (account.sequence_gaps, account.received) == (1, 6)
    _feed(ledger, "/t", [106, 108])  # the sequence starts again from 106
    assert dict(ledger.accounts())["/t"].sequence_gaps == 2


def test_custom_data_round_trip_and_log_lines() -> None:
    ledger = LossLedger(lambda name: 3 if name == "/b" else 0)
    for topic in ("/a", "/b"):
        ledger.topic(topic)
    _feed(ledger, "/a", [1, 2, 5])
    _feed(ledger, "/b", [1])
    ledger.write_failed("/a", 4)
    data = ledger.custom_data()
    assert data[LOST_KEY] == str(2 + 4 + 3)
    report = loss_from_custom_data(data)
    assert report == {name: account for name, account in ledger.accounts()}
    assert report["/a"].lost == 6 and report["/b"].lost == 3
    lines = ledger.summary_lines()
    assert lines == [
        "/a: lost 6 of 9 (missed 0, queue overflow 2, write errors 4)",
        "/b: lost 3 of 4 (missed 3, queue overflow 0, write errors 0)",
    ]
    assert loss_from_custom_data({}) is None
    with pytest.raises(ValueError, match="not a loss report"):
        loss_from_custom_data({REPORT_KEY: "[1, 2"})


def _bag_with_loss(bag: Path, loss: dict[str, TopicLoss] | None) -> None:
    with BagWriter(bag) as writer:
        writer.add_topic("/chatter", "std_msgs/msg/String", [QosProfile()])
        for i in range(20):
            writer.write("/chatter", serialize_message(String(data=f"m{i}")), 1000 + i)
        if loss is not None:
            report = {k: v.to_dict() for k, v in loss.items()}
            writer.custom_data.update(
                {
                    LOST_KEY: str(sum(t.lost for t in loss.values())),
                    REPORT_KEY: json.dumps(report),
                }
            )


def test_bag_info_shows_the_loss_and_rosbags_reads_the_report(tmp_path: Path, capsys) -> None:
    bag = tmp_path / "lossy"
    _bag_with_loss(bag, {"/chatter": TopicLoss(received=20, sequence_gaps=7, missed=2)})
    text = format_summary(summarize(bag))
    assert "Lost:              7 messages" in text
    assert "/chatter         7 lost: missed 2, queue overflow 5, write errors 0" in text
    # also from the .mcap file alone (its rosbag2 record carries the same custom_data)
    assert summarize(bag_files(bag)[0]).lost == 7
    assert mrr_main(["bag-info", "--json", str(bag)]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["lost"] == 7 and doc["loss"]["/chatter"]["queue_overflow"] == 5
    with Rosbag2Reader(bag) as reader:
        assert reader.storage.metadata.custom[LOST_KEY] == "7"  # rosbags reads custom_data
    clean, foreign = tmp_path / "clean", tmp_path / "foreign"
    _bag_with_loss(clean, {"/chatter": TopicLoss(received=20)})
    _bag_with_loss(foreign, None)
    assert "Lost:              0" in format_summary(summarize(clean))
    assert "not counted" in format_summary(summarize(foreign))


def test_a_chunk_the_disk_refuses_is_counted_and_the_rest_still_recovers(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    bag = tmp_path / "full"
    writer = BagWriter(bag, chunk_size=1 << 20)
    writer.add_topic("/chatter", "std_msgs/msg/String", [QosProfile()])
    for i in range(30):
        writer.write("/chatter", serialize_message(String(data=f"a{i}")), 1000 + i)
    writer.flush()  # 30 on disk
    for i in range(12):
        writer.write("/chatter", serialize_message(String(data=f"b{i}")), 2000 + i)
    real_write = mcap_file.os.write

    def disk_full(fd: int, data: bytes) -> int:
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(mcap_file.os, "write", disk_full)
    with pytest.raises(OSError, match="No space"):
        writer.flush()
    assert writer.unwritten() == {"/chatter": 12}
    monkeypatch.setattr(mcap_file.os, "write", real_write)
    assert writer.message_count == 30
    writer.close()
    assert is_finalised(bag_files(bag)[0])
    assert BagMetadata.from_yaml((bag / "metadata.yaml").read_text()).message_count == 30
    with AnyReader([bag]) as reader:
        assert sum(1 for _ in reader.messages()) == 30


def test_recovery_keeps_the_loss_report(tmp_path: Path) -> None:
    bag = tmp_path / "killed"
    writer = BagWriter(bag, chunk_size=1 << 20)
    writer.add_topic("/chatter", "std_msgs/msg/String", [QosProfile()])
    for i in range(10):
        writer.write("/chatter", serialize_message(String(data=f"m{i}")), 1000 + i)
    writer.flush()
    writer.custom_data[LOST_KEY] = "5"
    writer.write_metadata()  # what the node does when its count changes
    # a copy taken now is what SIGKILL leaves: the file not finalised, metadata.yaml with the count
    crashed = tmp_path / "crashed"
    crashed.mkdir()
    shutil.copy(writer.current_file, crashed / "crashed_0.mcap")
    shutil.copy(bag / "metadata.yaml", crashed / "metadata.yaml")
    writer.close()
    assert not is_finalised(crashed / "crashed_0.mcap")
    _reports, meta = recover_bag(crashed)
    assert meta.message_count == 10
    assert BagMetadata.from_yaml((crashed / "metadata.yaml").read_text()).custom_data == {
        LOST_KEY: "5"
    }


def test_record_passes_the_queue_depth_and_refuses_a_useless_one() -> None:
    import argparse

    from mrr_bringup.commands import record
    from mrr_bringup.exceptions import MrrError

    parser = argparse.ArgumentParser()
    record.register(parser.add_subparsers())
    ros = record.recorder_arguments(parser.parse_args(["record", "/a", "--queue-depth", "50"]))
    assert ros[ros.index("queue_depth:=50") - 1] == "-p"
    assert not any(
        a.startswith("queue_depth")
        for a in record.recorder_arguments(parser.parse_args(["record", "/a"]))
    )
    with pytest.raises(MrrError, match="at least 1"):
        record.recorder_arguments(parser.parse_args(["record", "/a", "--queue-depth", "0"]))
