"""The tier check of tests/conftest.py: a test without exactly one tier fails collection."""

from __future__ import annotations

from pathlib import Path

import pytest

pytest_plugins = ("pytester",)
pytestmark = pytest.mark.unit


def test_a_test_without_exactly_one_tier_fails_collection(pytester: pytest.Pytester) -> None:
    pytester.makeconftest((Path(__file__).parent / "conftest.py").read_text(encoding="utf-8"))
    pytester.makeini(
        "[pytest]\nmarkers =\n    unit: u\n    sim: s\n    cli: c\n    slow: long\n"
        "addopts = -m 'not slow'\n"
    )
    pytester.makepyfile(
        test_some="""
        import pytest

        pytestmark = pytest.mark.sim

        def test_tiered():
            pass

        @pytest.mark.cli
        def test_two_tiers():
            pass
        """,
        test_other="""
        import pytest

        def test_untiered():
            pass

        @pytest.mark.unit
        @pytest.mark.slow
        def test_slow_and_tiered():
            pass

        @pytest.mark.slow
        def test_slow_untiered():
            pass
        """,
    )
    result = pytester.runpytest("--collect-only", "-q")
    assert result.ret == pytest.ExitCode.USAGE_ERROR
    err = result.stderr.str()
    assert "test_some.py::test_two_tiers: cli and sim" in err
    assert "test_other.py::test_untiered: no tier" in err
    assert "test_other.py::test_slow_untiered: no tier" in err  # deselected, still checked
    assert "::test_tiered" not in err and "test_slow_and_tiered" not in err
    pytester.path.joinpath("test_other.py").unlink()
    pytester.makepyfile(test_some="import pytest\n\n@pytest.mark.unit\ndef test_ok():\n    pass\n")
    assert pytester.runpytest("-q").ret == pytest.ExitCode.OK
