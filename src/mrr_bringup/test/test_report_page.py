"""The report page of a run: stage marks, joint legend, door arc in the door's frame, a page
that stands alone (relative links, the run's figures and video, links to the other runs)."""

from __future__ import annotations

import json
import math
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from mrr_bringup.report import BagData, Series, _base_to_world, fit_circle

from mrr_bringup import report


def _demo_summary(arm_bag: Path) -> None:
    """The demo's summary.json beside the bag (two runs, the bag is 'force')."""
    force = {
        "strategy": "force",
        "success": True,
        "door_angle_deg": 30.13,
        "bag": f"{arm_bag}/force_0.mcap",
        "mean_knob_force_along_pull_n": 22.7,
        "peak_internal_force_n": 1.67,
        "control_rate_hz": 249.9,
        "latency_p50_ms": 6.6,
        "latency_p99_ms": 50.2,
    }
    other = {"strategy": "multimode", "bag": f"{arm_bag.parent}/multimode/multimode_0.mcap"}
    runs = [force, other]
    (arm_bag.parent / "summary.json").write_text(json.dumps({"runs": runs}))


@pytest.fixture(scope="module")
def page(shared_arm_bag: Path) -> Path:
    """The report of the bag as the demo makes it: transforms added first, then the report."""
    from mrr_bringup.bag_frames import add_frames_to_bag

    _demo_summary(shared_arm_bag)
    add_frames_to_bag(shared_arm_bag)  # a protobuf channel the ROS 2 decoder cannot read
    out = shared_arm_bag.parent / "report_force"
    report.build_report(shared_arm_bag, out, progress=False)
    return out


def test_the_page_opens_with_the_runs_figures_video_and_links(page: Path) -> None:
    index = (page / "index.html").read_text()
    head = index[: index.index("<figure><img")]
    for text in ("30.13 deg", "22.7 N", "1.67 N", "249.9 Hz", "6.6 ms", "50.2 ms", "yes"):
        assert text in head, text
    assert "<video" in head and (page / "run.mp4").stat().st_size > 1000
    assert 'href="../report_multimode/index.html"' in index
    # every figure has its caption
    assert index.count("<figure><img") == index.count("<figcaption>") - 1 == 6


def test_the_page_works_from_a_copied_folder(page: Path, tmp_path: Path) -> None:
    index = (page / "index.html").read_text()
    links = re.findall(r"(?:src|href)=['\"]([^'\"]+)['\"]", index)
    assert links and all(not link.startswith(("/", "file:")) for link in links)
    assert str(page.parent) not in index and str(tmp_path) not in index
    copy = tmp_path / "elsewhere"
    shutil.copytree(page, copy)
    for link in links:
        if not link.startswith("../"):
            assert (copy / link).exists(), link


def test_stage_marks_and_joint_names_in_the_plots(arm_bag: Path, tmp_path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = report.load(arm_bag, progress=False)
    assert [s for _t, s in data.stages] == ["approach", "grasp", "pull", "reposition"]
    fig, ax = plt.subplots()
    ax.plot([0, 3], [0, 1])
    report.mark_stages(ax, data.stages)
    marked = [line.get_xdata()[0] for line in ax.lines[1:]]
    np.testing.assert_allclose(marked, [t for t, _ in data.stages])
    assert [a.get_text() for a in ax.texts] == ["approach", "grasp", "pull", "reposition"]
    plt.close(fig)
    torques = report._joint_torques(data)
    assert list(torques) == ["waist", "shoulder", "elbow"]  # joint names, joint-state order
    colours = report.joint_colours([f"j{i}" for i in range(12)])
    assert len(set(colours.values())) == 12


def test_the_door_arc_is_fitted_in_the_doors_frame(rng) -> None:
    """A wrist centre on a 0.75 m arc about the hinge while the cart turns and drives."""
    n = 300
    t = np.linspace(0.0, 30.0, n)
    rho = np.radians(np.linspace(0.0, 30.0, n))
    world = np.column_stack([0.75 * np.sin(rho), 0.75 * np.cos(rho), np.full(n, 1.0)])
    # the cart repositions twice: jumps in x, y and yaw between the pulls
    cart = np.array(
        [[0.9 + 0.1 * (k // 100), 0.3 - 0.05 * (k // 100), 0.1 * (k // 100)] for k in range(n)]
    )
    c, s = np.cos(cart[:, 2]), np.sin(cart[:, 2])
    dx, dy = world[:, 0] - cart[:, 0], world[:, 1] - cart[:, 1]
    base = np.column_stack([c * dx + s * dy, -s * dx + c * dy, world[:, 2]])
    data = BagData(cart=Series(list(t), [list(row) for row in cart]))
    back = _base_to_world(data, t, base)
    np.testing.assert_allclose(back, world, atol=1e-9)
    cx, cy, r = fit_circle(back[:, :2])
    assert math.isclose(r, 0.75, abs_tol=1e-6) and math.hypot(cx, cy) < 1e-6
    _cx, _cy, r_base = fit_circle(base[:, :2])  # what the old report fitted: no door arc
    assert abs(r_base - 0.75) > 0.05


def test_screenshot_of_the_page_in_headless_chromium(page: Path, tmp_path: Path) -> None:
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    if browser is None:
        pytest.skip("no chromium on this machine (Debian: apt-get install chromium)")
    shot = tmp_path / "page.png"
    subprocess.run(
        [browser, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
         f"--screenshot={shot}", "--window-size=1100,900", (page / "index.html").as_uri()],
        check=True, capture_output=True, timeout=120,
    )  # fmt: skip
    from PIL import Image

    image = np.asarray(Image.open(shot).convert("RGB"))
    assert image.shape[:2] == (900, 1100)
    assert image.std() > 10  # the page rendered (text, table, images), not a blank sheet
