"""The thesis-5.4.2 walk of ``benchmarks/placement_study.py``: what it reports and refuses."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import mrr_description
import pytest
from mrr_supervisor.model import ArmModel

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "placement_study.py"


@pytest.fixture(scope="module")
def study():
    spec = importlib.util.spec_from_file_location("placement_study", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_spherical_wrist_follows_the_door_from_the_thesis_placements(study) -> None:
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


def test_the_dauj_cannot_start_from_30_deg_and_says_why(study) -> None:
    model = ArmModel(mrr_description.get_assembly("thesis_arm").urdf())
    out = study.walk(model, "thesis_arm", 30.0, step_deg=2.0)
    assert not out["reached"] and out["door_reached_deg"] is None
    assert "cannot follow the knob" in out["message"]


def test_the_command_line_writes_json_and_refuses_bad_input(study, tmp_path, capsys) -> None:
    code = study.main(
        ["-o", str(tmp_path), "--assembly", "thesis_arm_spherical", "--waist-start-deg", "0",
         "--step-deg", "5"]
    )  # fmt: skip
    assert code == 0
    data = json.loads((tmp_path / "placement_study.json").read_text())
    assert [e["waist_start_deg"] for e in data["placement_study"]] == [0.0]
    assert "| thesis_arm_spherical | +0 | 30.0 |" in (tmp_path / "placement_study.md").read_text()
    capsys.readouterr()
    assert study.main(["--assembly", "no_such_arm"]) == 2
    assert "no_such_arm" in capsys.readouterr().err
    assert study.main(["--step-deg", "0"]) == 2
    assert "--step-deg" in capsys.readouterr().err
