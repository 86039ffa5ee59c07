"""Outputs that are never half-written: write to a temporary file beside the target, rename.

* :func:`check_writable` says, before any work is done, whether a path can be written: only a
  regular file (or a new name in an existing, writable folder) can; a directory, device, FIFO or
  socket cannot, nor a file or folder that nobody may write (mode bits without any ``w``, which
  is refused even for root: the owner marked it read-only on purpose). A symlink is resolved to
  its target, which is what gets written.
* :func:`atomic_output` / :func:`atomic_write_text` write through a temporary file
  ``.STEM.XXXX.SUFFIX`` in the target's folder, then rename it over the target. The target keeps
  its permission bits (a 0600 file stays 0600); a new file gets the mode ``open(path, "w")``
  would give. A target with other hard links is rewritten in place (after the temporary file is
  complete) so the links keep sharing it.
* While the output is written, SIGINT and SIGTERM are held back: the write completes, then the
  signal is delivered (so a plan already found survives one Ctrl-C). A second signal during the
  write aborts it: the temporary file is removed and the target is left as it was.
"""

from __future__ import annotations

import os
import shutil
import signal
import stat
import tempfile
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

_HELD_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def default_file_mode() -> int:
    """The mode a plain ``open(path, "w")`` would give a new file (0666 less the umask)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def _kind(mode: int) -> str | None:
    """What a non-regular file is, in words (None for a regular file)."""
    if stat.S_ISREG(mode):
        return None
    if stat.S_ISDIR(mode):
        return "a directory"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISFIFO(mode):
        return "a FIFO"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def _read_only(path: Path, st: os.stat_result) -> bool:
    """True when ``path`` may not be written: no ``w`` bit, no access, or a read-only mount."""
    if st.st_mode & 0o222 == 0:
        return True
    need = os.W_OK | (os.X_OK if stat.S_ISDIR(st.st_mode) else 0)
    if not os.access(path, need):
        return True
    try:
        return bool(os.statvfs(path).f_flag & os.ST_RDONLY)
    except OSError:
        return False


def check_writable(path: str | os.PathLike, *, make_folders: bool = False) -> Path:
    """Return the real file ``path`` names (symlinks resolved) if an output can be written there.

    Args:
        path: the output file.
        make_folders: a missing folder is fine when the nearest existing one above it is a
            writable folder (the writer will make the rest).

    Raises:
        ValueError: one line naming ``path`` when it is a directory, a device, a FIFO or a
            socket, when the file or its folder is not writable, or when its folder is missing
            (and ``make_folders`` is False).
    """
    given = os.fspath(path)
    if not given:
        raise ValueError("output path is empty")
    target = Path(os.path.realpath(given))
    shown = given if os.path.realpath(given) == os.path.abspath(given) else f"{given} (-> {target})"
    try:
        st = target.stat()
    except FileNotFoundError:
        st = None
    except OSError as e:
        raise ValueError(f"{shown}: cannot be written ({e.strerror})") from None
    if st is not None:
        kind = _kind(st.st_mode)
        if kind is not None:
            raise ValueError(f"{shown}: is {kind}, not a regular file; give a file name")
        if _read_only(target, st):
            raise ValueError(f"{shown}: is not writable")
    folder = target.parent
    if make_folders:
        while not folder.exists() and folder.parent != folder:
            folder = folder.parent
    try:
        fst = folder.stat()
    except FileNotFoundError:
        raise ValueError(f"{shown}: folder {folder} does not exist") from None
    except OSError as e:
        raise ValueError(f"{shown}: folder {folder} cannot be used ({e.strerror})") from None
    if not stat.S_ISDIR(fst.st_mode):
        raise ValueError(f"{shown}: {folder} is not a folder")
    if _read_only(folder, fst):
        raise ValueError(f"{shown}: folder {folder} is not writable")
    return target


class _HeldSignals:
    """Hold SIGINT/SIGTERM back while active; a second one aborts by raising KeyboardInterrupt."""

    def __init__(self) -> None:
        self.pending: int | None = None
        self.saved: dict[int, object] = {}

    def _handler(self, signum: int, frame: object) -> None:
        if self.pending is not None:  # the second signal: the user insists, abort the write
            raise KeyboardInterrupt
        self.pending = signum

    def __enter__(self) -> _HeldSignals:
        if threading.current_thread() is threading.main_thread():  # signal() works only there
            for sig in _HELD_SIGNALS:
                if signal.getsignal(sig) is not None:  # None: a C handler we could not restore
                    self.saved[sig] = signal.signal(sig, self._handler)
        return self

    def __exit__(self, *exc: object) -> None:
        for sig, old in self.saved.items():
            signal.signal(sig, old)
        self.saved.clear()

    def deliver(self) -> None:
        """Send the held signal again, now that the original handlers are back."""
        if self.pending is not None:
            signum, self.pending = self.pending, None
            signal.raise_signal(signum)


@contextmanager
def atomic_output(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path in the target's folder; on success it replaces ``path``.

    :func:`check_writable` first refuses what cannot be written; then missing folders are
    made. On any exception the temporary file is removed and ``path`` is untouched. The suffix of
    ``path`` is kept, so writers that infer the format from it (matplotlib) work.

    Raises:
        ValueError: from :func:`check_writable`, or naming ``path`` when writing it fails.
    """
    target = check_writable(path, make_folders=True)
    target.parent.mkdir(parents=True, exist_ok=True)
    held = _HeldSignals()
    with held:
        fd, tmp_name = tempfile.mkstemp(
            dir=target.parent, prefix=f".{target.stem}.", suffix=target.suffix
        )
        os.close(fd)
        tmp = Path(tmp_name)
        try:
            yield tmp
            _commit(tmp, target)
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise
    held.deliver()


def _commit(tmp: Path, target: Path) -> None:
    """Move the finished ``tmp`` onto ``target``, keeping the target's mode and hard links."""
    try:
        st = target.stat()
    except FileNotFoundError:
        st = None
    try:
        with open(tmp, "rb") as f:
            os.fsync(f.fileno())
        if st is not None and st.st_nlink > 1:  # rename would split the links: copy in place
            with open(tmp, "rb") as src, open(target, "r+b") as dst:
                dst.truncate(0)
                shutil.copyfileobj(src, dst)
                dst.flush()
                os.fsync(dst.fileno())
            tmp.unlink()
            return
        os.chmod(tmp, stat.S_IMODE(st.st_mode) if st is not None else default_file_mode())
        if st is not None:
            try:  # keep the owner too where we may (root, or our own file)
                os.chown(tmp, st.st_uid, st.st_gid)
            except PermissionError:
                pass
        os.replace(tmp, target)
    except OSError as e:
        raise ValueError(f"{target}: cannot be written ({e.strerror or e})") from None


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    with atomic_output(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
