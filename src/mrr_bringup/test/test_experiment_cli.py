"""`mrr experiment friction` as a user runs it: JSON shape, seed and mismatch change the numbers."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[3]


def _friction(tmp_path: Path, *args: str) -> dict:
    out = tmp_path / f"f{len(list(tmp_path.iterdir()))}.json"
    result = subprocess.run(
        [str(ROOT / "mrr"), "experiment", "friction", "--module", "mrr2", "--json", str(out),
         "--plot", str(out.with_suffix(".png")), *args],
        capture_output=True, text=True, timeout=120, check=False,
        env=dict(os.environ, MRR_SKIP_SETUP="1"),
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    assert "Reduction" in result.stdout
    assert out.with_suffix(".png").stat().st_size > 10_000
    return json.loads(out.read_text())


def _torques(report: dict) -> list[float]:
    return [r["torque_nm"] for r in report["results"]]


def test_friction_experiment_json_and_its_dependence_on_seed_and_mismatch(tmp_path: Path) -> None:
    base = _friction(tmp_path, "--seed", "1", "--mismatch", "15")
    assert base["module"] == "mrr2" and base["seed"] == 1 and base["mismatch_pct"] == 15.0
    keys = {(r["strategy"], r["direction"]) for r in base["results"]}
    strategies = ("none", "trend", "model", "torque_feedback", "torque_loop")
    assert keys == {(s, d) for s in strategies for d in ("positive", "negative")}
    assert all(r["torque_nm"] > 0 for r in base["results"])
    assert _torques(_friction(tmp_path, "--seed", "2", "--mismatch", "15")) != _torques(base)
    assert _torques(_friction(tmp_path, "--seed", "1", "--mismatch", "5")) != _torques(base)


def test_unknown_module_is_a_clear_error(tmp_path: Path) -> None:
    result = subprocess.run(
        [str(ROOT / "mrr"), "experiment", "friction", "--module", "huge"],
        capture_output=True, text=True, timeout=60, check=False,
        env=dict(os.environ, MRR_SKIP_SETUP="1"),
    )  # fmt: skip
    assert result.returncode != 0
    assert "Traceback" not in result.stderr
    assert "huge" in result.stderr
