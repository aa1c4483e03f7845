"""Reading what a user hands in and writing what the project hands out, safely.

- :func:`read_capped` / :func:`open_text_capped`: only a regular file is read
  (a FIFO, a device such as ``/dev/zero`` or a folder is refused before a byte
  is read, so nothing blocks or fills the memory), and only up to a size cap,
  checked before reading.
- :func:`atomic_output` and :class:`PendingFile`: every output file is written
  to a temporary file in its own folder and renamed into place once complete,
  so a failed write (a full disk, a file-size limit, an interrupt) leaves the
  previous file as it was and never a partial one.
- :func:`refuse_overwriting`: an output path that is one of the command's
  inputs is refused.
"""

from __future__ import annotations

import contextlib
import io
import os
import secrets
import stat
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import IO, Any

from robot_tt import RobotTTError

MIB = 1 << 20


class FileError(RobotTTError):
    """A file cannot be read or written as asked (one line, naming the file)."""


def _describe(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISFIFO(mode):
        return "a pipe (FIFO)"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def _open_regular(path: Path, cap_bytes: int) -> int:
    """A read-only descriptor of ``path`` once it is known to be a regular file of at
    most ``cap_bytes``. A special file is refused from its ``stat`` without being opened;
    the open does not block on a FIFO swapped in meanwhile (``O_NONBLOCK``) nor take a
    terminal, and the checks are made again on the opened file itself."""
    try:
        before = os.stat(path)
    except OSError as exc:
        raise FileError(f"{path}: cannot read ({exc.strerror})") from None
    _check_regular(path, before, cap_bytes)
    flags = os.O_RDONLY | os.O_NONBLOCK | os.O_NOCTTY | os.O_CLOEXEC
    try:
        fd = os.open(path, flags)
    except OSError as exc:
        raise FileError(f"{path}: cannot read ({exc.strerror})") from None
    try:
        _check_regular(path, os.fstat(fd), cap_bytes)
        os.set_blocking(fd, True)
    except BaseException:
        os.close(fd)
        raise
    return fd


def _check_regular(path: Path, info: os.stat_result, cap_bytes: int) -> None:
    if not stat.S_ISREG(info.st_mode):
        raise FileError(f"{path}: cannot read {_describe(info.st_mode)}; give a file")
    if info.st_size > cap_bytes:
        raise FileError(
            f"{path}: {info.st_size:,} bytes, more than the {cap_bytes:,} this file may hold"
        )


def read_capped(path: Path | str, cap_bytes: int) -> bytes:
    """The bytes of a regular file of at most ``cap_bytes`` (:class:`FileError` else)."""
    file = Path(path)
    fd = _open_regular(file, cap_bytes)
    with os.fdopen(fd, "rb") as handle:
        data = handle.read(cap_bytes + 1)  # a file that grew since the check stops here
    if len(data) > cap_bytes:
        raise FileError(f"{file}: more than the {cap_bytes:,} bytes this file may hold")
    return data


class _CappedReader(io.RawIOBase):
    """A raw reader that refuses to go past ``cap_bytes`` (a file growing while read)."""

    def __init__(self, fd: int, cap_bytes: int, name: Path) -> None:
        self._file = os.fdopen(fd, "rb", buffering=0)
        self._left = cap_bytes
        self._cap = cap_bytes
        self._name = name

    def readable(self) -> bool:
        return True

    def readinto(self, buffer: memoryview) -> int:  # type: ignore[override]
        got = self._file.readinto(buffer)
        if got:
            self._left -= got
            if self._left < 0:
                raise FileError(f"{self._name}: more than the {self._cap:,} bytes it may hold")
        return got or 0

    def close(self) -> None:
        self._file.close()
        super().close()


def open_text_capped(
    path: Path | str, cap_bytes: int, encoding: str = "utf-8", newline: str | None = None
) -> io.TextIOWrapper:
    """A text stream of a regular file of at most ``cap_bytes`` (checked before reading and
    while reading), for files too large to hold as one string."""
    file = Path(path)
    raw = _CappedReader(_open_regular(file, cap_bytes), cap_bytes, file)
    return io.TextIOWrapper(io.BufferedReader(raw), encoding=encoding, newline=newline)


_NAME_BYTES = 255
"""The longest file name most file systems take."""


class PendingFile:
    """An output file being written: a temporary file beside ``target`` (with its
    suffix, so writers that go by the suffix pick the format) that :meth:`commit`
    renames into place and :meth:`discard` removes. As a context manager it commits
    when the block ends without an error and discards otherwise.

    The new file gets the permissions a plain new file would (0666 less the umask),
    or those of the file it replaces; a target that is a symbolic link is written
    through it (the link stays, the file it names is replaced).
    """

    def __init__(self, target: Path | str) -> None:
        self.target = Path(target)
        real = Path(os.path.realpath(self.target))  # through a link; never raises on a loop
        self._destination = real
        suffix = f".part{real.suffix}"
        stem = real.name.encode()[: _NAME_BYTES - len(suffix) - 20].decode(errors="ignore")
        try:
            mode = stat.S_IMODE(os.stat(real).st_mode)
        except OSError:
            mode = 0o666  # a new file: the kernel applies the umask
        for _ in range(100):
            name = real.with_name(f".{stem}.{secrets.token_hex(6)}{suffix}")
            try:
                fd = os.open(name, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_CLOEXEC, mode)
            except FileExistsError:
                continue
            except OSError as exc:
                raise FileError(f"cannot write {self.target}: {exc.strerror or exc}") from None
            break
        else:
            raise FileError(f"cannot write {self.target}: no free temporary name")
        if mode != 0o666:
            with contextlib.suppress(OSError):
                os.fchmod(fd, mode)  # the replaced file's mode, whatever the umask
        self.fd: int | None = fd
        self.path = name
        self._done = False

    def open(self, mode: str = "w", **open_kwargs: Any) -> IO[Any]:
        """The temporary file as a Python file (it owns the descriptor from then on)."""
        if self.fd is None:
            raise FileError(f"{self.target}: already opened or finished")
        fd, self.fd = self.fd, None
        return open(fd, mode, **open_kwargs)

    def commit(self) -> Path:
        """Rename the finished file into place, and make the rename durable."""
        if self._done:
            raise FileError(f"{self.target}: already finished")
        self._close_fd()
        try:
            os.replace(self.path, self._destination)
        except OSError as exc:
            self.discard()
            raise FileError(f"cannot write {self.target}: {exc.strerror or exc}") from None
        self._done = True
        with contextlib.suppress(OSError):  # the folder's entry survives a crash
            folder = os.open(self._destination.parent, os.O_RDONLY | os.O_CLOEXEC)
            try:
                os.fsync(folder)
            finally:
                os.close(folder)
        return self.target

    def discard(self) -> None:
        """Remove the temporary file; the target keeps what it held."""
        self._done = True
        self._close_fd()
        with contextlib.suppress(OSError):
            self.path.unlink()

    def _close_fd(self) -> None:
        if self.fd is not None:
            with contextlib.suppress(OSError):
                os.close(self.fd)
            self.fd = None

    def __enter__(self) -> PendingFile:
        return self

    def __exit__(self, kind: object, error: object, trace: object) -> None:
        if kind is None:
            self.commit()
        else:
            self.discard()


@contextlib.contextmanager
def atomic_output(path: Path | str, mode: str = "w", **open_kwargs: Any) -> Iterator[IO[Any]]:
    """Write ``path`` through a :class:`PendingFile`: the file is renamed into place when
    the block ends without an error; on an error ``path`` keeps what it held. Yields the
    open file (text for ``mode="w"``, bytes for ``"wb"``). A failure to write is
    :class:`FileError`."""
    with PendingFile(path) as pending:
        try:
            with pending.open(mode, **open_kwargs) as handle:
                yield handle
                handle.flush()
                os.fsync(handle.fileno())
        except OSError as exc:
            raise FileError(f"cannot write {pending.target}: {exc.strerror or exc}") from None


def refuse_overwriting(output: Path | str, inputs: Iterable[Path | str], what: str) -> None:
    """Refuse an output path that names one of the inputs (the same file, by any name)."""
    out = Path(output)
    for given in inputs:
        source = Path(given)
        try:
            same = out.exists() and source.exists() and os.path.samefile(out, source)
        except OSError:
            same = False
        if same or os.path.realpath(out) == os.path.realpath(source):  # a loop never raises
            raise FileError(f"{what} {out} is one of the inputs ({source}); give another path")


def excerpt(text: str, limit: int = 40) -> str:
    """``text`` quoted for an error message, cut to about ``limit`` characters (a
    5,000-digit number is not echoed in full)."""
    if len(text) <= limit:
        return repr(text)
    return repr(text[:limit]) + f"... ({len(text):,} characters)"
