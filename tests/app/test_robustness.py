"""A careless or hostile user: interrupts, special files, failed writes, absurd numbers,
unprintable metadata and degenerate data. Nothing hangs, nothing is lost, nothing
absurd passes, and no input ever gets a traceback."""

from __future__ import annotations

import argparse
import contextlib
import csv
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from strategy.features import FEATURE_NAMES

pytestmark = [
    pytest.mark.cli,
    pytest.mark.skipif(not sys.platform.startswith("linux"), reason="uses /proc and FIFOs"),
]


def one_line_error(err: str) -> bool:
    lines = err.strip().splitlines()
    return len(lines) == 1 and "error" in lines[0] and "Traceback" not in err


def weight_doc(**metadata: object) -> dict[str, object]:
    return {"weights": {n: 0.05 * i for i, n in enumerate(FEATURE_NAMES)}, "metadata": metadata}


@contextlib.contextmanager
def deadline(seconds: int) -> Iterator[None]:
    """Fail (rather than hang the suite) if the block takes longer than ``seconds``."""

    def expired(signum: int, frame: object) -> None:
        raise TimeoutError(f"still running after {seconds} s: it blocked")

    previous = signal.signal(signal.SIGALRM, expired)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


def robot_tt(*args: str, **kwargs: object) -> subprocess.Popen[str]:
    """``python -m robot_tt ARGS`` in a session of its own (as a shell runs a job)."""
    return subprocess.Popen(
        [sys.executable, "-m", "robot_tt", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        **kwargs,  # type: ignore[arg-type]
    )


def session_processes(session: int, workers_only: bool = False) -> list[int]:
    """The live processes of a session (read from /proc); ``workers_only`` leaves out
    the command itself and multiprocessing's resource tracker."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            command = (entry / "cmdline").read_bytes()
        except OSError:
            continue
        if int(fields[3]) != session or fields[0] == "Z":
            continue
        if workers_only and (int(entry.name) == session or b"resource_tracker" in command):
            continue
        found.append(int(entry.name))
    return found


def wait_for_workers(proc: subprocess.Popen[str], count: int, timeout_s: float) -> None:
    end = time.monotonic() + timeout_s
    while len(session_processes(proc.pid, workers_only=True)) < count:
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < end, "the workers never started"
        time.sleep(0.1)


def interrupt(proc: subprocess.Popen[str], times: int) -> tuple[float, str]:
    """Ctrl-C ``times`` times at the terminal (SIGINT to the whole process group); the
    seconds until the command exited after the first, and its stderr."""
    start = time.monotonic()
    for _ in range(times):
        os.killpg(proc.pid, signal.SIGINT)
        time.sleep(0.05)
    try:
        _, err = proc.communicate(timeout=5)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        pytest.fail("the command did not stop within 5 s of Ctrl-C")
    return time.monotonic() - start, err


def no_process_left(session: int) -> bool:
    end = time.monotonic() + 2.0
    while session_processes(session):
        if time.monotonic() > end:
            return False
        time.sleep(0.05)
    return True


# --- 1. interrupts ------------------------------------------------------------------------


def test_two_ctrl_c_stop_a_parallel_evaluate_with_no_worker_left() -> None:
    proc = robot_tt("evaluate", "--points", "400", "--jobs", "2")
    wait_for_workers(proc, 2, timeout_s=120)
    time.sleep(1.0)  # the workers are playing points
    seconds, err = interrupt(proc, times=2)
    assert proc.returncode == 130 and seconds < 2
    last = err.strip().splitlines()[-1]
    assert last.startswith("robot-tt evaluate: interrupted after ") and "of 400 points" in last
    assert "Traceback" not in err
    assert no_process_left(proc.pid)


def test_no_worker_outlives_a_killed_parent() -> None:
    proc = robot_tt("evaluate", "--points", "400", "--jobs", "2")
    wait_for_workers(proc, 2, timeout_s=120)
    os.kill(proc.pid, signal.SIGKILL)  # no chance to clean up
    proc.communicate(timeout=5)
    assert no_process_left(proc.pid)


def test_ctrl_c_stops_the_experiment_and_writes_nothing(tmp_path: Path) -> None:
    out = tmp_path / "experiment"
    proc = robot_tt("demos", "--jobs", "2", "--out", str(out))
    wait_for_workers(proc, 2, timeout_s=120)
    seconds, err = interrupt(proc, times=1)
    assert proc.returncode == 130 and seconds < 2
    assert "interrupted after" in err and "nothing written" in err and "Traceback" not in err
    assert not out.exists()
    assert no_process_left(proc.pid)


# --- 2. only regular files, of a capped size ----------------------------------------------


@pytest.fixture
def special_files(tmp_path: Path) -> dict[str, Path]:
    fifo = tmp_path / "fifo.json"
    os.mkfifo(fifo)
    zero = tmp_path / "zero.json"
    zero.symlink_to("/dev/zero")
    demos_fifo = tmp_path / "fifo_demos"
    demos_fifo.mkdir()
    os.mkfifo(demos_fifo / "strokes.csv")
    demos_zero = tmp_path / "zero_demos"
    demos_zero.mkdir()
    (demos_zero / "strokes.csv").symlink_to("/dev/zero")
    big = tmp_path / "big.json"
    big.write_text(json.dumps(weight_doc(pad="x" * (2 << 20))))
    return {
        "fifo": fifo,
        "zero": zero,
        "demos_fifo": demos_fifo,
        "demos_zero": demos_zero,
        "big": big,
    }


@pytest.mark.parametrize(
    ("args", "kinds"),
    [
        (("weights", "show", "{f}"), ("fifo", "zero", "big")),
        (("match", "--weights", "{f}"), ("fifo", "zero")),
        (
            (
                "learn",
                "--demos",
                "{f}",
                "--expert",
                "E",
                "--method",
                "mmg",
                "--out",
                "{tmp}/w.json",
            ),
            ("demos_fifo", "demos_zero"),
        ),
    ],
)
def test_a_fifo_or_a_device_is_refused_at_once(
    special_files: dict[str, Path], tmp_path: Path, args: tuple[str, ...], kinds: tuple[str, ...]
) -> None:
    for kind in kinds:
        argv = [a.format(f=special_files[kind], tmp=tmp_path) for a in args]
        proc = robot_tt(*argv)
        try:
            out, err = proc.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            pytest.fail(f"{kind}: robot-tt {' '.join(argv)} blocked")
        assert proc.returncode in (1, 2) and one_line_error(err), (kind, err)
        assert "MemoryError" not in err and out == ""


# --- 3. atomic outputs, never over an input -----------------------------------------------


@pytest.fixture(scope="module")
def demos(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from robot_tt.app.cli import main

    folder = tmp_path_factory.mktemp("demos")
    assert main(["synth-demos", "--out", str(folder), "--strokes", "600", "--seed", "4"]) == 0
    return folder


def learn_args(demos: Path, out: Path, method: str = "mmg") -> list[str]:
    return [
        "learn",
        "--demos",
        str(demos),
        "--expert",
        "Expert",
        "--method",
        method,
        "--out",
        str(out),
    ]


def test_a_learn_whose_write_fails_keeps_the_previous_weight_file(
    demos: Path, tmp_path: Path
) -> None:
    import resource

    out = tmp_path / "w.json"
    out.write_text(json.dumps(weight_doc(method="previous")))
    before = out.read_bytes()

    def small_files() -> None:  # the disk "fills" after 300 bytes of any file
        resource.setrlimit(resource.RLIMIT_FSIZE, (300, 300))

    proc = robot_tt(*learn_args(demos, out), preexec_fn=small_files)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 1 and one_line_error(err) and "cannot write" in err, err
    assert out.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["w.json"]  # no partial file left


def test_learn_refuses_to_write_over_its_own_input(run_cli, demos: Path) -> None:  # type: ignore[no-untyped-def]
    data = demos / "strokes.csv"
    before = data.read_bytes()
    ran = run_cli(*learn_args(demos, data))
    assert ran.status == 1 and one_line_error(ran.err) and "is one of the inputs" in ran.err
    assert data.read_bytes() == before


def test_weights_show_refuses_to_plot_over_the_weight_file(run_cli, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    f = tmp_path / "w.json"
    f.write_text(json.dumps(weight_doc()))
    ran = run_cli("weights", "show", str(f), "--plot", str(f))
    assert ran.status == 1 and "is one of the inputs" in ran.err
    assert json.loads(f.read_text())["weights"]


# --- 4. whatever the loader accepts can be printed, and never drives the terminal ---------


def test_metadata_with_a_lone_surrogate_or_escape_codes_is_printed_escaped(tmp_path: Path) -> None:
    f = tmp_path / "w\x1b[31m.json"  # the file's name too
    text = json.dumps(weight_doc(note="\ud800", evil="\x1b[2J\x1b]0;owned\x07", tab="a\tb"))
    f.write_text(text)  # json.dumps escapes them: the file is valid ASCII JSON
    proc = robot_tt("weights", "show", str(f), env={**os.environ, "PYTHONIOENCODING": "utf-8"})
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0 and "Traceback" not in err, err
    assert "\x1b" not in out and "\x07" not in out and "\t" not in out
    assert "note=\\ud800" in out and "evil=\\x1b[2J" in out and "w\\x1b[31m.json" in out


# --- 5. absurd numbers --------------------------------------------------------------------


def test_absurd_weights_and_demonstration_values_are_one_line_errors(
    run_cli, demos: Path, tmp_path: Path
) -> None:  # type: ignore[no-untyped-def]
    f = tmp_path / "w.json"
    doc = weight_doc()
    doc["weights"]["smash"] = 1e308  # type: ignore[index]
    f.write_text(json.dumps(doc))
    for args in (("weights", "show", str(f)), ("match", "--weights", str(f))):
        ran = run_cli(*args)
        assert ran.status in (1, 2) and one_line_error(ran.err) and "beyond +-1e+06" in ran.err
    rows = list(csv.reader((demos / "strokes.csv").open()))
    for column, value, message in (
        ("out_speed", "1e300", "out_speed must lie within [0, 40]"),
        ("game", "-2", "game must lie from 0"),
        ("target_x", "1e300", "target_x must lie within [-10, 10]"),
    ):
        bad = [list(r) for r in rows]
        bad[3][rows[0].index(column)] = value
        folder = tmp_path / column
        folder.mkdir()
        with (folder / "strokes.csv").open("w", newline="") as handle:
            csv.writer(handle).writerows(bad)
        ran = run_cli(*learn_args(folder, tmp_path / "out.json"))
        assert ran.status == 1 and one_line_error(ran.err)
        assert f"{folder / 'strokes.csv'}:4: {message}" in ran.err
        assert not (tmp_path / "out.json").exists()


# --- 6. learning that cannot learn --------------------------------------------------------


def strokes_folder(tmp_path: Path, name: str, rows: list[list[str]]) -> Path:
    folder = tmp_path / name
    folder.mkdir()
    with (folder / "strokes.csv").open("w", newline="") as handle:
        csv.writer(handle).writerows(rows)
    return folder


def assert_no_method_learns(run_cli, folder: Path, tmp_path: Path, message: str) -> None:  # type: ignore[no-untyped-def]
    for method in ("mmg", "mms", "re"):
        out = tmp_path / f"{method}.json"
        ran = run_cli(*learn_args(folder, out, method))
        assert ran.status == 1 and one_line_error(ran.err) and ran.out == "", ran.err
        assert message in ran.err and not out.exists()


def test_learning_from_the_expert_alone_fails_and_writes_nothing(
    run_cli, demos: Path, tmp_path: Path
) -> None:  # type: ignore[no-untyped-def]
    rows = list(csv.reader((demos / "strokes.csv").open()))
    only = strokes_folder(tmp_path, "only", [rows[0], *(r for r in rows[1:] if r[0] == "Expert")])
    assert_no_method_learns(run_cli, only, tmp_path, "nothing to contrast the expert with")


def test_learning_from_a_twin_of_the_expert_fails_and_writes_nothing(
    run_cli, demos: Path, tmp_path: Path
) -> None:  # type: ignore[no-untyped-def]
    # A second subject that played exactly the expert's rallies: nothing tells them
    # apart, and MMS would otherwise scale rounding noise up to unit-norm weights.
    rows = list(csv.reader((demos / "strokes.csv").open()))
    expert = [r for r in rows[1:] if r[0] == "Expert" and r[1] == "competitive"]
    twin = strokes_folder(tmp_path, "twin", [rows[0], *expert, *(["Twin", *r[1:]] for r in expert)])
    assert_no_method_learns(run_cli, twin, tmp_path, "nothing tells the expert apart")


# --- 7. the small ones --------------------------------------------------------------------


def test_a_bad_weight_file_is_refused_before_the_simulator_loads(tmp_path: Path) -> None:
    probe = (
        "import sys; from robot_tt.app.cli import main; "
        f"status = main(['match', '--weights', {str(tmp_path / 'missing.json')!r}]); "
        "print(status, [m for m in ('mujoco', 'pinocchio', 'sim.scenario') if m in sys.modules])"
    )
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=60)
    assert done.stdout.split(maxsplit=1) == ["2", "[]\n"], done


LEARN_RE = "learn --demos {demos} --expert Expert --method re --out".split()


@pytest.mark.parametrize(
    "args",
    [
        (*LEARN_RE, "{tmp}/no/w.json"),
        (*LEARN_RE, "{tmp}"),
        ("demos", "--out", "{file}"),
        ("synth-demos", "--out", "{file}"),
        ("evaluate", "--plot", "{file}"),
        ("match", "--video", "{tmp}/no/m.mp4"),
        ("weights", "show", "mms", "--plot", "{tmp}"),
        # A file system that refuses what the permissions allow (root passes every check):
        ("demos", "--out", "/proc/robot_tt_demos"),
        ("evaluate", "--plot", "/proc/robot_tt_plots"),
        ("sweep", "--weights", "mms", "--out", "/proc/robot_tt.jsonl"),
    ],
)
def test_an_output_that_cannot_be_written_is_refused_before_any_work(
    run_cli, demos: Path, tmp_path: Path, args: tuple[str, ...]
) -> None:  # type: ignore[no-untyped-def]
    file = tmp_path / "a_file"
    file.write_text("keep")
    argv = [a.format(demos=demos, tmp=tmp_path, file=file) for a in args]
    ran = run_cli(*argv)
    assert ran.status == 2 and one_line_error(ran.err), ran.err
    assert file.read_text() == "keep" and sorted(p.name for p in tmp_path.iterdir()) == ["a_file"]


def test_weights_show_reads_the_shipped_names(run_cli) -> None:  # type: ignore[no-untyped-def]
    ran = run_cli("weights", "show", "mms")
    assert ran.status == 0 and ran.out.startswith("mms  (metadata: method=mms")


# --- no traceback, whatever the file ------------------------------------------------------


BAD_FILES = {
    "missing": None,
    "folder": "dir",
    "empty": b"",
    "garbage": bytes(range(256)) * 4,
    "not_json": b"{",
    "huge_number": b'{"weights": {"elbow": 1' + b"0" * 5000 + b"}}",
    "deep": b"[" * 100000,
    "csv_header_only": b"subject,condition\n",
    "fifo": "fifo",
    "zero": "zero",
}

FILE_COMMANDS = (
    ("weights", "show", "{f}"),
    ("learn", "--demos", "{f}", "--expert", "E", "--method", "re", "--out", "{tmp}/w.json"),
    ("loso", "--demos", "{f}", "--expert", "E"),
    ("match", "--weights", "{f}"),
    ("rally", "--weights", "{f}"),
    ("drill", "--weights", "{f}"),
    ("drill", "--balls-file", "{f}"),
    ("evaluate", "--weights", "{f}"),
)


def make_bad_file(tmp_path: Path, kind: str) -> Path:
    path = tmp_path / f"bad_{kind}.json"
    content = BAD_FILES[kind]
    if content == "dir":
        path.mkdir()
    elif content == "fifo":
        os.mkfifo(path)
    elif content == "zero":
        path.symlink_to("/dev/zero")
    elif isinstance(content, bytes):
        path.write_bytes(content)
    return path


@pytest.mark.parametrize("args", FILE_COMMANDS, ids=lambda a: "-".join(a[:2]))
def test_no_bad_file_gets_a_traceback_from_any_command(
    run_cli, tmp_path: Path, args: tuple[str, ...]
) -> None:  # type: ignore[no-untyped-def]
    for kind in BAD_FILES:
        f = make_bad_file(tmp_path, kind)
        argv = [a.format(f=f, tmp=tmp_path) for a in args]
        with deadline(60):
            ran = run_cli(*argv)
        assert ran.status in (1, 2), (kind, ran)
        assert ran.out == "" and one_line_error(ran.err), (kind, ran.err)
        assert not (tmp_path / "w.json").exists()


def _commands() -> list[tuple[tuple[str, ...], argparse.ArgumentParser]]:
    """Every (sub-)command's words and parser, from the root parser itself."""
    from robot_tt.app.cli import build_parser

    found = []

    def walk(words: tuple[str, ...], parser: argparse.ArgumentParser) -> None:
        subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
        if not subs:
            found.append((words, parser))
        for action in subs:
            for name, child in action.choices.items():
                walk((*words, name), child)

    walk((), build_parser())
    return found


BAD_VALUES = ("", "-1", "nan", "1e999", "9" * 5000, "\x1b[2J", "\ud800", "0x10")


def _bad_argument_lists() -> list[tuple[str, ...]]:
    out = []
    for words, parser in _commands():
        out.append((*words, "--no-such-option"))
        for action in parser._actions:
            option = next((o for o in action.option_strings if o.startswith("--")), None)
            if option is None or action.nargs == 0:
                continue
            if action.type is not None:
                out.extend((*words, option, v) for v in BAD_VALUES)
            elif action.choices is not None:
                out.extend((*words, option, v) for v in ("bogus", "\x1b[2J"))
    return out


BAD_ARGUMENTS = _bad_argument_lists()


def test_every_command_gets_one_line_for_every_bad_argument(run_cli) -> None:  # type: ignore[no-untyped-def]
    assert len(BAD_ARGUMENTS) > 100  # every command, every typed option, several values
    for argv in BAD_ARGUMENTS:
        with deadline(30):
            ran = run_cli(*argv)
        assert ran.status == 2 and ran.out == "", argv
        assert one_line_error(ran.err) and "\x1b" not in ran.err, (argv, ran.err)
