"""The shared options of the robot-tt commands: one reader of --weights, the records' JSON."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from robot_tt.app.options import SYNTHETIC_EXPERT, UsageError, weights_arg
from robot_tt.app.play import DrillReport
from sim.drill import drill_summary


@pytest.mark.unit
def test_weights_arg_reads_shipped_names_files_and_the_defaults(tmp_path: Path) -> None:
    from strategy.synthetic import expert_weights
    from strategy.weights import load_weights, shipped_path

    mms = weights_arg("mms")
    assert mms.name == "mms"
    assert (mms.weights.vector == load_weights(shipped_path("mms")).vector).all()
    file = tmp_path / "w.json"
    load_weights(shipped_path("centre")).save(file)
    assert weights_arg(str(file)).name == str(file)
    assert weights_arg(None, "re").name == "re"
    expert = weights_arg(None)
    assert expert.name == SYNTHETIC_EXPERT
    assert (expert.weights.vector == expert_weights().vector).all()
    with pytest.raises(UsageError):
        weights_arg("nothing")
    with pytest.raises(UsageError):
        weights_arg(str(tmp_path / "missing.json"))


@pytest.mark.unit
def test_drill_report_prints_every_figure_of_the_summary(drill_keys: tuple[str, ...]) -> None:
    summary = drill_summary([])  # no balls: every figure is still there, empty or None
    assert tuple(summary.to_dict()) == drill_keys
    doc = DrillReport(7, "mms", summary, 1.5, None).to_dict()
    # The shipped balls, as rally balls.
    source = {"balls_file": None, "serves": False, "serve_style": None}
    assert doc == {"seed": 7, "weights": "mms", **source, **summary.to_dict(), "wall_s": 1.5}
    lines = list(DrillReport(7, "mms", summary, 1.5, None, "b.json", True).lines())
    assert "balls of b.json" in lines[0] and "legal serves" in lines[0]
    served = DrillReport(7, "mms", summary, 1.5, None, None, True, "short_backspin")
    assert "short_backspin serves of the virtual opponent" in next(iter(served.lines()))
    assert summary.return_rate is None and summary.heat_map["counts"] == [[0] * 3] * 3


@pytest.mark.cli
def test_rally_takes_a_shipped_name_like_drill_and_match(run_cli) -> None:  # type: ignore[no-untyped-def]
    out = run_cli("rally", "--weights", "mms", "--json")
    assert out.status == 0, out.err
    assert json.loads(out.out)["strokes"]


@pytest.mark.unit
def test_every_option_with_a_default_says_it_in_help() -> None:
    import argparse

    from robot_tt.app.cli import build_parser

    def parsers(p: argparse.ArgumentParser) -> list[argparse.ArgumentParser]:
        found = [p]
        for a in p._actions:
            if isinstance(a, argparse._SubParsersAction):
                for child in a.choices.values():
                    found += parsers(child)
        return found

    missing = [
        f"{p.prog} {a.option_strings[0]}"
        for p in parsers(build_parser())
        for a in p._actions
        if a.option_strings
        and not (a.default is None or a.default is False or a.default == argparse.SUPPRESS)
        and a.help != argparse.SUPPRESS
        and "default" not in (a.help or "")
    ]
    assert missing == []
    evaluate = next(p for p in parsers(build_parser()) if p.prog.endswith(" evaluate"))
    assert "(default competitive)" in evaluate.format_help()  # the opponent, said
