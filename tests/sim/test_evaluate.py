"""Win rates of weight files: the robot's points, paired point by point, over processes."""

from __future__ import annotations

import json

import numpy as np
import pytest

from sim.evaluate import WeightsEvaluation, evaluate, paired_difference, wilson_interval


@pytest.mark.unit
def test_wilson_interval_matches_the_textbook() -> None:
    lo, hi = wilson_interval(8, 10)
    assert lo == pytest.approx(0.4902, abs=1e-4) and hi == pytest.approx(0.9433, abs=1e-4)
    assert wilson_interval(0, 20)[0] == 0.0 and wilson_interval(20, 20)[1] == 1.0
    lo, hi = wilson_interval(200, 400)
    assert hi - lo == pytest.approx(2 * 1.96 * 0.5 / np.sqrt(400), rel=0.01)


@pytest.mark.unit
def test_the_paired_difference_counts_only_the_split_points() -> None:
    # 10 points only the first file won, 2 only the second, 30 both, 58 neither.
    this = [True] * 10 + [False] * 2 + [True] * 30 + [False] * 58
    other = [False] * 10 + [True] * 2 + [True] * 30 + [False] * 58
    d = paired_difference(this, other)
    assert d.only_this == 10 and d.only_other == 2 and d.difference == pytest.approx(0.08)
    # McNemar's exact test: 2 P(X <= 2) for X ~ Binomial(12, 1/2) = 2 (1 + 12 + 66) / 4096.
    assert d.mcnemar_p == pytest.approx(2 * 79 / 4096)
    se = np.sqrt((12 / 100 - 0.08**2) / 100)
    assert d.ci95 == pytest.approx((0.08 - 1.959964 * se, 0.08 + 1.959964 * se))
    same = paired_difference(this, this)
    assert same.difference == 0.0 and same.mcnemar_p == 1.0 and same.ci95 == (0.0, 0.0)


def check_paired(results: list[WeightsEvaluation]) -> None:
    """Every file played the same points; the second is paired with the first."""
    first, second = results
    assert first.paired is None and second.against == "mms" and second.paired is not None
    assert second.paired == paired_difference(second.won_points, first.won_points)
    assert len(first.won_points) == 2 and sum(first.won_points) == first.won
    for r in results:
        assert r.points == 2 and 0.0 <= r.ci95[0] <= r.win_rate <= r.ci95[1] <= 1.0
        assert int(r.heat_map.sum()) <= r.returned


@pytest.mark.sim
def test_evaluate_plays_the_same_points_for_every_file_and_pairs_them() -> None:
    # Against the competitive opponent: short points (the nice one rallies on with centre).
    check_paired(evaluate(["mms", "centre"], "competitive", points=2, seed=4, jobs=1))


@pytest.mark.sim
@pytest.mark.slow
def test_evaluate_is_paired_and_does_not_depend_on_the_processes() -> None:
    one = evaluate(["mms", "centre"], "nice", points=2, seed=4, jobs=1)
    two = evaluate(["mms", "centre"], "nice", points=2, seed=4, jobs=2)
    assert [r.to_dict() for r in one] == [r.to_dict() for r in two]
    check_paired(one)


@pytest.mark.cli
def test_evaluate_json_and_bad_weights(run_cli) -> None:  # type: ignore[no-untyped-def]
    # One point, on a pool of two processes: the pool's code at the cost of one point.
    args = ("--weights", "random", "--points", "1", "--opponent", "competitive", "--jobs", "2")
    out = run_cli("evaluate", *args, "--json")
    assert out.status == 0, out.err
    (doc,) = json.loads(out.out)
    for key in ("weights", "points", "win_rate", "ci95", "return_rate"):
        assert key in doc
    bad = run_cli("evaluate", "--weights", "mms", "--weights", "nosuch.json")
    assert bad.status == 2 and bad.err.count("\n") == 1, bad.err
