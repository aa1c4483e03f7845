"""Reading only regular files up to a cap, and writing outputs atomically."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from robot_tt.core.files import (
    FileError,
    PendingFile,
    atomic_output,
    excerpt,
    open_text_capped,
    read_capped,
    refuse_overwriting,
)

pytestmark = pytest.mark.unit


def test_a_regular_file_is_read_up_to_its_cap(tmp_path: Path) -> None:
    f = tmp_path / "a.json"
    f.write_bytes(b"x" * 100)
    assert read_capped(f, 100) == b"x" * 100
    with pytest.raises(FileError, match="100 bytes, more than the 99"):
        read_capped(f, 99)
    with open_text_capped(f, 100) as handle:
        assert handle.read() == "x" * 100


def test_a_fifo_a_device_and_a_folder_are_refused_before_reading(tmp_path: Path) -> None:
    fifo = tmp_path / "pipe.json"
    os.mkfifo(fifo)  # nobody writes to it: reading would block for ever
    zero = tmp_path / "zero.json"
    zero.symlink_to("/dev/zero")  # reading would fill the memory
    for path, what in ((fifo, "pipe"), (zero, "device"), (tmp_path, "folder")):
        with pytest.raises(FileError, match=what):
            read_capped(path, 1 << 20)
        with pytest.raises(FileError, match=what):
            open_text_capped(path, 1 << 20)
    with pytest.raises(FileError, match="No such file"):
        read_capped(tmp_path / "missing.json", 10)


def test_an_output_replaces_the_old_file_only_once_complete(tmp_path: Path) -> None:
    out = tmp_path / "w.json"
    out.write_text("old")
    with pytest.raises(RuntimeError), atomic_output(out) as handle:
        handle.write("half of the new")
        raise RuntimeError("the write failed part-way")
    assert out.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["w.json"]  # no temporary left
    with atomic_output(out) as handle:
        handle.write("new")
    assert out.read_text() == "new"
    assert oct(out.stat().st_mode & 0o777) == oct(0o666 & ~_umask())


def test_a_replaced_file_keeps_its_mode_and_a_link_is_written_through(tmp_path: Path) -> None:
    private = tmp_path / "private.json"
    private.write_text("old")
    private.chmod(0o600)
    with atomic_output(private) as handle:
        handle.write("new")
    assert private.read_text() == "new" and private.stat().st_mode & 0o777 == 0o600
    real = tmp_path / "real.json"
    real.write_text("old")
    link = tmp_path / "link.json"
    link.symlink_to(real)
    with atomic_output(link) as handle:
        handle.write("through")
    assert link.is_symlink() and real.read_text() == "through"


def test_a_long_name_still_gets_a_temporary_file(tmp_path: Path) -> None:
    out = tmp_path / ("w" * 250 + ".json")
    with atomic_output(out) as handle:
        handle.write("x")
    assert out.read_text() == "x" and len(list(tmp_path.iterdir())) == 1


def test_a_pending_file_keeps_the_suffix_and_is_discarded_on_error(tmp_path: Path) -> None:
    target = tmp_path / "film.mp4"
    pending = PendingFile(target)
    assert pending.path.suffix == ".mp4" and pending.path.parent == tmp_path
    pending.path.write_bytes(b"frames")
    pending.discard()
    assert not target.exists() and list(tmp_path.iterdir()) == []
    with PendingFile(target) as pending:
        pending.path.write_bytes(b"frames")
    assert target.read_bytes() == b"frames"


def test_an_output_may_not_replace_an_input(tmp_path: Path) -> None:
    data = tmp_path / "strokes.csv"
    data.write_text("rows")
    (tmp_path / "link.csv").symlink_to(data)
    for out in (data, tmp_path / "link.csv", tmp_path / "." / "strokes.csv"):
        with pytest.raises(FileError, match="is one of the inputs"):
            refuse_overwriting(out, [data], "--out")
    refuse_overwriting(tmp_path / "w.json", [data], "--out")
    loop = tmp_path / "loop"
    loop.symlink_to(loop)
    refuse_overwriting(loop, [data], "--out")  # a link loop is not an input: no error


def test_long_values_are_cut_in_messages() -> None:
    assert excerpt("12") == "'12'"
    digits = "9" * 5000
    assert len(excerpt(digits)) < 80 and "5,000 characters" in excerpt(digits)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
