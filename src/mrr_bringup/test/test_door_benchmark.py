"""The door benchmark's pure parts (:mod:`mrr_bringup.door_benchmark`, issue 25): the seeded
draw, the ceiling figure, the strategies it accepts, the records and tables it writes."""

from __future__ import annotations

import math

import pytest

from mrr_bringup import door_benchmark as bench


def test_the_draw_is_seeded_and_stays_in_issue_25s_ranges():
    doors = bench.draw_doors(40, seed=1)
    assert doors == bench.draw_doors(40, seed=1)  # the same seed, the same doors
    assert doors != bench.draw_doors(40, seed=2)
    for name, (lo, hi) in bench.RANGES.items():
        values = [d[name] for d in doors]
        assert all(lo <= v <= hi for v in values), name
        assert max(values) - min(values) > 0.5 * (hi - lo), name  # spread over the range
    with pytest.raises(bench.BenchmarkError, match="--count"):
        bench.draw_doors(0, seed=1)


def test_both_hinge_sides_are_drawn_and_the_other_parameters_are_the_seeds_as_before():
    """The mirrored door comes from a stream of its own: seed 1's doors keep the radius,
    friction, closer... they had before the hinge side was drawn (doc/doors.md's figures)."""
    import numpy as np

    doors = bench.draw_doors(30, seed=1)
    sides = [d["hinge_side"] for d in doors]
    assert set(sides) == {"left", "right"}
    assert 8 <= sides.count("right") <= 22
    rng = np.random.default_rng(1)
    for door in doors:
        for name, (lo, hi) in bench.RANGES.items():
            assert door[name] == round(float(rng.uniform(lo, hi)), 3)
    assert doors[0]["knob_radius"] == 0.783  # the first door of doc/doors.md
    case = bench.door_case(dict(doors[0], hinge_side="right"))
    assert case.hinge_side == "right" and case.side == -1
    assert case.sim_parameters()["door.hinge_side"] == "right"


def test_the_quasi_static_need_is_5_2_with_the_closer_at_the_target():
    door = {"knob_radius": 0.8, "friction_moment": 18.0, "closer_preload": 4.0,
            "closer_stiffness": 10.0}  # fmt: skip
    expected = (18.0 + 4.0 + 10.0 * math.radians(30.0)) / 0.8
    assert bench.quasi_static_need(door, 30.0) == pytest.approx(expected)


def test_strategies_are_checked():
    assert bench.parse_strategies("force, position") == ["force", "position"]
    assert bench.parse_strategies("adaptive") == ["adaptive"]
    with pytest.raises(bench.BenchmarkError, match="unknown strategy 'pull'"):
        bench.parse_strategies("pull")
    with pytest.raises(bench.BenchmarkError, match="names none"):
        bench.parse_strategies(" , ")


def test_records_the_table_and_the_plot(tmp_path):
    doors = bench.draw_doors(2, seed=3)
    light = dict(doors[0], friction_moment=6.0, closer_stiffness=0.0, closer_preload=0.0)
    heavy = dict(doors[1], knob_radius=0.5, friction_moment=30.0, closer_preload=10.0)
    ok = {"success": True, "door_angle_deg": 30.1, "duration_s": 20.0, "bag": "b0",
          "mean_knob_force_along_pull_n": 20.0, "internal_force_p95_n": 1.0,
          "peak_knob_force_n": 22.0}  # fmt: skip
    failed = {"success": False, "message": "the door needs more than the pull ceiling",
              "bag": "b1"}  # fmt: skip
    runs = [
        bench.run_entry(0, light, "force", target_deg=30.0, pull_force=45.0, entry=ok),
        bench.run_entry(1, heavy, "force", target_deg=30.0, pull_force=45.0, entry=failed),
    ]
    assert runs[0]["within_ceiling"] and not runs[1]["within_ceiling"]
    assert runs[0]["internal_p95_pct_of_along"] == 5.0
    assert runs[0]["failure"] is None and "ceiling" in runs[1]["failure"]
    # every parameter drawn is recorded
    assert set(runs[0]["door"]) == {*bench.RANGES, "hinge_side"}
    s = bench.summary(runs)["force"]
    assert (s["success"], s["runs"], s["success_within_ceiling"], s["within_ceiling"]) == (
        1, 2, 1, 1,
    )  # fmt: skip
    text = bench.markdown(runs, seed=3)
    assert "| force | 1/2 | 1/1 |" in text
    assert "(beyond)" in text and "pull ceiling" in text
    bench.plot(runs, tmp_path / "doors.png")
    assert (tmp_path / "doors.png").stat().st_size > 1000


def test_a_run_the_host_stopped_is_told_from_one_the_strategy_lost():
    """The supervisor's late-cycle abort and a module lost with nothing cut are the host's;
    the ceiling, a stall of the door or a refused goal are the strategy's (no second try)."""
    late = "supervisor cycle 52 ms after the last one (bound 50 ms): this process hung or stalled"
    lost = "module 'waist' reported a fault, module lost (module lost): no state from node 1"
    for message in (late, lost):
        assert bench.is_host_failure({"success": False, "message": message})
    for message in ("the door needs more than the pull ceiling: 45.0 N", "the door does not open"):
        assert not bench.is_host_failure({"success": False, "message": message})
    assert not bench.is_host_failure({"success": True, "message": late})
