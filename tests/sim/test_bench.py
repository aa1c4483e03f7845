"""robot-tt bench: each speed figure with its baseline, measured in one run."""

from __future__ import annotations

import json

import pytest

pytestmark = pytest.mark.cli


def test_bench_json_gives_every_figure_with_its_baseline(run_cli) -> None:  # type: ignore[no-untyped-def]
    out = run_cli(
        "bench",
        *("--points", "1", "--match-games", "1", "--match-points-to-win", "1"),
        *("--evaluate-points", "1", "--irl-strokes", "300", "--json"),
    )
    assert out.status == 0, out.err
    doc = json.loads(out.out)
    rtf = doc["real_time_factor"]
    assert rtf["robot_in_the_loop"] > 0 and rtf["bare_mujoco_step"] > rtf["robot_in_the_loop"]
    assert rtf["world_in_sync_periods"] > rtf["world_one_step_at_a_time"] > 0
    dec = doc["decision_ms"]
    assert {"p50", "p99", "max", "first_search_p99", "replan_period_ms"} <= set(dec)
    assert dec["modelled_latency_ms"] == 20.0
    assert dec["p99_within_latency"] == (dec["p99"] <= dec["modelled_latency_ms"])
    assert dec["tick_p99_within_latency"] == (dec["tick_p99"] <= dec["modelled_latency_ms"])
    assert dec["tick_p99_within_period"] == (dec["tick_p99"] <= dec["tick_period_ms"] == 5.0)
    # A decision's checks go on over ticks: no tick decides longer than a whole decision.
    assert dec["ticks"] >= dec["count"] and dec["tick_max"] <= dec["max"] + 1e-9
    assert dec["check_cost_ms"] == 5.0 and 0.0 <= dec["over_model_share"] <= 1.0
    assert dec["modelled_p99"] >= dec["modelled_latency_ms"]
    assert doc["match"]["best_of"] == 1 and doc["match"]["points"] >= 1
    assert doc["evaluate"]["points"] == 1 and doc["evaluate"]["points_per_s_per_process"] > 0
    assert doc["tracker_update_us"]["per_detection"] > 0
    irl = doc["irl_s"]  # the one bench command times the IRL methods too
    assert {"mmg_s", "mms_s", "re_s", "features_once_s"} <= set(irl)
    assert 200 <= irl["strokes"] <= 400
    assert doc["seed"] == 0  # its input, with its figures
