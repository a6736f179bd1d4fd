"""The video of a run (mrr_bringup.video), decoded: its frames and duration against the bag's."""

from __future__ import annotations

import math
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest
from mrr_bringup.recorder import BagError
from mrr_bringup.video import VideoError, caption, frame_times, load_replay, render_video


def test_the_mp4_has_a_frame_per_tenth_of_the_bag_and_lasts_as_long(arm_bag: Path, tmp_path):
    out = tmp_path / "run.mp4"
    gif = tmp_path / "run.gif"
    info = render_video(arm_bag, out, fps=10.0, size=(160, 120), gif=gif, gif_every=3)
    replay = load_replay(arm_bag)
    frames = list(iio.imiter(out))
    meta = iio.immeta(out)
    assert len(frames) == info["frames"] == math.floor(replay.duration_s * 10.0) + 1
    assert abs(meta["fps"] - 10.0) < 1e-6
    # the video lasts the bag's duration, to one frame
    assert abs(len(frames) / meta["fps"] - replay.duration_s) <= 1.0 / meta["fps"]
    assert frames[0].shape == (120, 160, 3)
    # the arm moves: the frames differ
    assert np.abs(frames[0].astype(int) - frames[-1].astype(int)).mean() > 1.0
    # the caption band is drawn on every frame (white strip with dark text)
    assert frames[5][:18].mean() > 200 and frames[5][:18].min() < 100
    gif_frames = list(iio.imiter(gif))
    assert len(gif_frames) == math.ceil(info["frames"] / 3)
    assert gif.stat().st_size < 2_000_000


def test_the_replay_has_the_stages_and_the_door(arm_bag: Path) -> None:
    replay = load_replay(arm_bag)
    assert replay.stage == ["approach", "grasp", "pull", "reposition"]
    assert replay.at(replay.stage_t, replay.stage, 1.3) == "pull"
    assert math.isclose(math.degrees(replay.door[-1]), 10.0, abs_tol=1e-9)
    assert caption(1.3, "pull", math.radians(4.0)) == "t =   1.3 s   stage: pull   door:   4.0 deg"


def test_frame_times_cover_the_duration() -> None:
    np.testing.assert_allclose(frame_times(0.35, 10.0), [0.0, 0.1, 0.2, 0.3])
    with pytest.raises(VideoError, match="fps must be positive"):
        frame_times(1.0, 0.0)


def test_bags_without_what_a_video_needs_are_refused(tmp_path: Path) -> None:
    from mrr_bringup.recorder import BagWriter
    from mrr_bringup.rosbag2_schema import QosProfile
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    with BagWriter(tmp_path / "bare") as w:
        w.add_topic("/joint_states", "sensor_msgs/msg/JointState", [QosProfile()])
        w.write("/joint_states", serialize_message(JointState(name=["a"], position=[0.0])), 1)
    with pytest.raises(VideoError, match="no /robot_description"):
        render_video(tmp_path / "bare", tmp_path / "x.mp4")
    with pytest.raises(BagError, match="not a bag"):
        load_replay(tmp_path / "nothing")
