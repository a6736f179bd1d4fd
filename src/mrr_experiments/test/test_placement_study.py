"""The thesis-5.4.2 walk of :mod:`mrr_experiments.placement_study` (the command line of
``benchmarks/placement_study.py``), and the placement table of the graph's runs: what they
report and refuse."""

from __future__ import annotations

import json

import mrr_description
import pytest
from mrr_supervisor.model import ArmModel

from mrr_experiments import placement_study as study
from mrr_supervisor import placement


def test_the_spherical_wrist_follows_the_door_from_the_thesis_placements() -> None:
    model = ArmModel(mrr_description.get_assembly("thesis_arm_spherical").urdf())
    for waist in (0.0, 30.0):
        out = study.walk(model, "thesis_arm_spherical", waist, step_deg=2.0)
        assert out["reached"] and out["door_reached_deg"] == 30.0, out["message"]
        assert out["pull_force_n"] == pytest.approx(18.0 / 0.8)  # (5.2): F = M_f / r
        p2p = out["torque_p2p_nm"]
        assert all(v >= 0.0 for v in p2p.values())
        assert out["mrr_torque_p2p_sum_nm"] == pytest.approx(
            sum(p2p[j] for j in study.MRR_JOINTS), abs=2e-3
        )
        # the waist turns with the door's arc, and its range is most of the opening
        assert 20.0 < out["angle_range_deg"]["waist"] < 90.0


def test_the_dauj_cannot_start_from_30_deg_and_says_why() -> None:
    model = ArmModel(mrr_description.get_assembly("thesis_arm").urdf())
    out = study.walk(model, "thesis_arm", 30.0, step_deg=2.0)
    assert not out["reached"] and out["door_reached_deg"] is None
    assert "cannot follow the knob" in out["message"]


def test_the_command_line_writes_json_and_refuses_bad_input(tmp_path, capsys) -> None:
    code = study.main(
        ["-o", str(tmp_path), "--assembly", "thesis_arm_spherical", "--waist-start-deg", "0",
         "--step-deg", "5"]
    )  # fmt: skip
    assert code == 0
    data = json.loads((tmp_path / "placement_study.json").read_text())
    assert [e["waist_start_deg"] for e in data["placement_study"]] == [0.0]
    assert (
        "| thesis_arm_spherical | +0 | 22.5 | 30.0 |"
        in (tmp_path / "placement_study.md").read_text()
    )
    capsys.readouterr()
    assert study.main(["--pull-force", "-3"]) == 2
    assert "--pull-force" in capsys.readouterr().err
    assert study.main(["--assembly", "no_such_arm"]) == 2
    assert "no_such_arm" in capsys.readouterr().err
    assert study.main(["--step-deg", "0"]) == 2
    assert "--step-deg" in capsys.readouterr().err


def test_app_b_pull_ranks_the_thesis_order_by_size_not_by_fluctuation(tmp_path) -> None:
    """Thesis 5.4.2 with App. B's 40 N over 0-14 deg: size gives 0 < -30 < +30 (its plots),
    fluctuation (the criterion its text names) -30 < 0 < +30."""
    code = study.main(
        ["-o", str(tmp_path), "--assembly", "thesis_arm_spherical", "--pull-force", "40",
         "--target-deg", "14", "--step-deg", "1", "--waist-start-deg", "0", "30", "-30"]
    )  # fmt: skip
    assert code == 0
    data = json.loads((tmp_path / "placement_study.json").read_text())
    runs = {e["waist_start_deg"]: e for e in data["placement_study"]}
    assert all(e["reached"] and e["pull_force_n"] == 40.0 for e in runs.values())
    peak = {w: e["mrr_torque_peak_sum_nm"] for w, e in runs.items()}
    p2p = {w: e["mrr_torque_p2p_sum_nm"] for w, e in runs.items()}
    assert peak[0.0] < peak[-30.0] < peak[30.0]
    assert p2p[-30.0] < p2p[0.0] < p2p[30.0]
    # at waist 0 the pull lies in the arm's vertical plane: the waist torque starts at 0, so
    # its largest |tau| is its peak-to-peak; from +-30 deg it starts far from 0
    assert runs[0.0]["torque_peak_nm"]["waist"] == pytest.approx(
        runs[0.0]["torque_p2p_nm"]["waist"], abs=0.05
    )
    assert runs[30.0]["torque_peak_nm"]["waist"] > 2.0 * runs[30.0]["torque_p2p_nm"]["waist"]
    ranked = data["rankings"]["thesis_arm_spherical"]
    assert ranked["mrr_torque_peak_sum_nm"] == ["0 < -30 < +30"]
    assert ranked["mrr_torque_p2p_sum_nm"] == ["-30 < 0 < +30"]
    md = (tmp_path / "placement_study.md").read_text()
    assert "largest |torque|: 0 < -30 < +30" in md


def test_the_graph_placement_runs_report_and_rank_both_criteria() -> None:
    def run(w, fl, pk, success=True):
        joints = ("waist", "shoulder", "elbow")
        return {
            "waist_start_deg": w,
            "success": success,
            "torque_fluctuation_nm": dict(zip(joints, fl, strict=True)),
            "torque_peak_nm": dict(zip(joints, pk, strict=True)),
            "torque_std_nm": dict(zip(joints, (0.1, 0.2, 0.3), strict=True)),
        }

    entries = [
        run(0.0, (3.0, 2.0, 1.0), (3.0, 20.0, 9.0)),  # p-p 6, peak 32
        run(30.0, (1.0, 1.0, 1.0), (10.0, 20.0, 9.0)),  # p-p 3, peak 39
        run(-30.0, (2.0, 1.5, 1.0), (6.0, 20.0, 9.0)),  # p-p 4.5, peak 35
        run(15.0, (0.1, 0.1, 0.1), (1.0, 1.0, 1.0), success=False),  # not ranked
    ]
    assert placement.placement_figures(entries[0]) == {
        "mrr_torque_p2p_sum_nm": 6.0,
        "mrr_torque_peak_sum_nm": 32.0,
        "mrr_torque_std_sum_nm": 0.6,
    }
    assert (
        placement.placement_figures({"torque_peak_nm": {"waist": 1.0}})["mrr_torque_peak_sum_nm"]
        is None
    )
    md = placement.placement_table(entries)
    assert "peak-to-peak torque: +30 < -30 < 0" in md
    assert "largest |torque|: 0 < -30 < +30" in md
    assert "| 6.0 (3) | 32.0 (1) |" in md
    assert "| 0.3 (-) | 3.0 (-) |" in md  # the failed run has figures and no rank
