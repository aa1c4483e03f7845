"""The README's code works as written: every command parses, the cheap ones run in order
in a scratch folder (as a newcomer pastes them), and every JSON weight example in the
docs loads."""

from __future__ import annotations

import json
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

RUN = ("cp", "sed", "weights", "synth-demos", "learn")
"""What runs (the rest only parses): a few seconds in all."""


def blocks(path: Path, language: str) -> list[str]:
    """The fenced code blocks of ``language`` in a Markdown file, in order."""
    text = path.read_text(encoding="utf-8")
    return re.findall(rf"^```{language}\n(.*?)^```", text, flags=re.MULTILINE | re.DOTALL)


def commands(block: str) -> list[list[str]]:
    """The shell commands of a block: continuation lines joined, comments dropped."""
    out = []
    for line in block.replace("\\\n", " ").splitlines():
        words = shlex.split(line, comments=True)
        if words:
            out.append(words)
    return out


@pytest.mark.cli
def test_the_readmes_commands_parse_and_the_cheap_ones_run(
    run_cli, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:  # type: ignore[no-untyped-def]
    from robot_tt.app.cli import build_parser

    monkeypatch.chdir(tmp_path)
    (tmp_path / "examples").symlink_to(ROOT / "examples")
    ran = 0
    for block in blocks(ROOT / "README.md", "sh")[1:]:  # the first: install, run, test
        for words in commands(block):
            if words[0] in ("cp", "sed"):
                subprocess.run(words, check=True, cwd=tmp_path)
                ran += 1
                continue
            assert words[0] == "robot-tt", words
            args = words[1:]
            build_parser().parse_args(args)  # every option it shows exists
            if args[0] in RUN:
                out = run_cli(*args)
                assert out.status == 0, (words, out.err)
                ran += 1
    assert ran >= 6
    assert json.loads((tmp_path / "learned.json").read_text())["metadata"]["method"] == "mms"


@pytest.mark.unit
def test_every_weight_file_shown_in_the_docs_loads() -> None:
    from strategy.weights import RewardWeights

    found = 0
    for page in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        for block in blocks(page, "json"):
            doc = json.loads(block)
            if "weights" in doc:
                RewardWeights.from_mapping(doc["weights"])
                found += 1
    assert found >= 1


@pytest.mark.sim
def test_the_readmes_python_runs() -> None:
    (snippet,) = blocks(ROOT / "README.md", "python")
    out = subprocess.run(
        [sys.executable, "-c", snippet], capture_output=True, text=True, timeout=300
    )
    assert out.returncode == 0, out.stderr


def anchors(path: Path) -> set[str]:
    """GitHub's anchors of a Markdown file's headings."""
    found, fence = set(), False
    for line in path.read_text(encoding="utf-8").splitlines():
        if line.startswith("```"):
            fence = not fence
        elif not fence and line.startswith("#"):
            title = line.lstrip("#").strip().lower()
            found.add(re.sub(r"[^a-z0-9 _-]", "", title).replace(" ", "-"))
    return found


@pytest.mark.unit
def test_every_link_between_the_readme_and_the_docs_arrives() -> None:
    pages = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    broken = []
    for page in pages:
        text = page.read_text(encoding="utf-8")
        for target in re.findall(r"\]\(([^)#\s]*\.md)?(#[^)\s]*)?\)", text):
            file, anchor = target
            if not file and not anchor:
                continue
            where = (page.parent / file).resolve() if file else page
            if not where.exists():
                broken.append(f"{page.name}: {file}")
            elif anchor and anchor[1:] not in anchors(where):
                broken.append(f"{page.name}: {file}{anchor}")
    assert broken == []
