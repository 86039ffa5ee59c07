"""gcm_env.atomic: only regular files are written, modes and links kept, signals leave no debris."""

from __future__ import annotations

import os
import signal
import socket
import stat
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

import pytest

from gcm_env.atomic import atomic_output, atomic_write_text, check_writable, default_file_mode

REPO = Path(__file__).resolve().parent.parent


def leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("."))


# ----------------------------------------------------------------------------- refused targets


def test_directory_is_refused(tmp_path):
    with pytest.raises(ValueError, match="is a directory"):
        check_writable(tmp_path)
    with pytest.raises(ValueError, match="is a directory"):
        atomic_write_text(tmp_path, "x")
    assert leftovers(tmp_path) == []


def test_character_device_is_refused_and_kept():
    before = os.stat("/dev/null")
    with pytest.raises(ValueError, match=r"/dev/null: is a device"):
        atomic_write_text("/dev/null", "x")
    after = os.stat("/dev/null")
    assert stat.S_ISCHR(after.st_mode) and after.st_ino == before.st_ino


def test_fifo_is_refused(tmp_path):
    fifo = tmp_path / "f.json"
    os.mkfifo(fifo)
    with pytest.raises(ValueError, match="is a FIFO"):
        atomic_write_text(fifo, "x")
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)


def test_socket_is_refused():
    folder = Path(tempfile.mkdtemp(prefix="gcm"))  # short: AF_UNIX paths are limited to ~100 B
    path = folder / "s"
    sock = socket.socket(socket.AF_UNIX)
    try:
        sock.bind(str(path))
        with pytest.raises(ValueError, match="is a socket"):
            check_writable(path)
    finally:
        sock.close()
        path.unlink()
        folder.rmdir()


def test_read_only_file_is_refused_and_untouched(tmp_path):
    path = tmp_path / "p.json"
    path.write_text("old")
    path.chmod(0o444)
    with pytest.raises(ValueError, match="p.json: is not writable"):
        atomic_write_text(path, "new")
    assert path.read_text() == "old"
    assert leftovers(tmp_path) == []


def test_read_only_folder_is_refused(tmp_path):
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o555)
    try:
        with pytest.raises(ValueError, match=r"folder .*ro is not writable"):
            check_writable(folder / "p.json")
    finally:
        folder.chmod(0o755)


def test_missing_folder_is_refused_by_the_check(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        check_writable(tmp_path / "no" / "p.json")
    with pytest.raises(ValueError, match="empty"):
        check_writable("")


def test_missing_folders_are_fine_when_they_can_be_made(tmp_path):
    assert check_writable(tmp_path / "a" / "b" / "p.json", make_folders=True).name == "p.json"
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(ValueError, match="not a folder|Not a directory"):
        check_writable(blocker / "sub" / "p.json", make_folders=True)
    with pytest.raises(ValueError, match="not a folder|Not a directory"):
        atomic_write_text(blocker / "sub" / "p.json", "x")


def test_error_is_one_line_and_names_the_path(tmp_path):
    with pytest.raises(ValueError) as e:
        check_writable(tmp_path)
    assert "\n" not in str(e.value) and str(tmp_path) in str(e.value)


# ----------------------------------------------------------------------------- what is written


def test_new_file_gets_the_default_mode_and_folders_are_made(tmp_path):
    path = tmp_path / "a" / "b" / "p.json"
    atomic_write_text(path, "x")
    assert path.read_text() == "x"
    assert stat.S_IMODE(path.stat().st_mode) == default_file_mode()


def test_private_file_stays_private(tmp_path):
    path = tmp_path / "p.json"
    path.write_text("old")
    path.chmod(0o600)
    atomic_write_text(path, "new")
    assert path.read_text() == "new"
    assert stat.S_IMODE(path.stat().st_mode) == 0o600


def test_symlink_target_is_written_and_link_kept(tmp_path):
    real = tmp_path / "real.json"
    real.write_text("old")
    link = tmp_path / "link.json"
    link.symlink_to(real)
    assert check_writable(link) == real.resolve()
    atomic_write_text(link, "new")
    assert link.is_symlink() and real.read_text() == "new"


def test_dangling_symlink_creates_its_target(tmp_path):
    link = tmp_path / "link.json"
    link.symlink_to(tmp_path / "made.json")
    atomic_write_text(link, "x")
    assert link.is_symlink() and (tmp_path / "made.json").read_text() == "x"


def test_hard_links_keep_sharing_the_file(tmp_path):
    a = tmp_path / "a.json"
    a.write_text("old")
    b = tmp_path / "b.json"
    os.link(a, b)
    atomic_write_text(a, "new")
    assert b.read_text() == "new" and a.stat().st_ino == b.stat().st_ino
    assert leftovers(tmp_path) == []


def test_exception_in_the_body_leaves_target_untouched(tmp_path):
    path = tmp_path / "p.json"
    path.write_text("old")
    with pytest.raises(RuntimeError), atomic_output(path) as tmp:
        tmp.write_text("half")
        raise RuntimeError
    assert path.read_text() == "old" and leftovers(tmp_path) == []


# ----------------------------------------------------------------------------- signals


@pytest.fixture
def default_sigint():
    """Python's own SIGINT handler for the test: a process started in the background by a
    shell without job control inherits SIGINT ignored, and an ignored signal is, rightly, not
    delivered after the write either."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


def test_one_sigint_during_the_write_is_delivered_after_it(tmp_path, default_sigint):
    path = tmp_path / "p.json"
    before = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    with pytest.raises(KeyboardInterrupt), atomic_output(path) as tmp:
        signal.raise_signal(signal.SIGINT)  # held back: the write goes on
        tmp.write_text("complete")
    assert path.read_text() == "complete" and leftovers(tmp_path) == []
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == before


def test_two_signals_abort_the_write(tmp_path, default_sigint):
    path = tmp_path / "p.json"
    path.write_text("old")
    with pytest.raises(KeyboardInterrupt), atomic_output(path) as tmp:
        tmp.write_text("half")
        signal.raise_signal(signal.SIGTERM)
        signal.raise_signal(signal.SIGINT)
    assert path.read_text() == "old" and leftovers(tmp_path) == []


WRITER = textwrap.dedent(
    """
    import sys, time
    from pathlib import Path
    from gcm_env.atomic import atomic_output
    with atomic_output(sys.argv[1]) as tmp:
        tmp.write_text("start")
        print("writing", flush=True)
        while not Path(sys.argv[2]).exists():  # the test has sent its signals
            time.sleep(0.01)
        tmp.write_text("complete")
    time.sleep(30)  # only reached when the held SIGTERM was not delivered after the write
    """
)


# Two different signals: two of the same kind may merge into one before the handler runs.
@pytest.mark.parametrize(
    "signals", [(signal.SIGTERM,), (signal.SIGTERM, signal.SIGINT)], ids=["one", "two"]
)
def test_sigterm_in_a_real_process_leaves_no_temporary_file(tmp_path, signals):
    path = tmp_path / "out" / "p.json"
    path.parent.mkdir()
    go = tmp_path / "signals-sent"
    proc = subprocess.Popen(
        [sys.executable, "-c", WRITER, str(path), str(go)],
        stdout=subprocess.PIPE,
        text=True,
        cwd=REPO,
    )
    assert proc.stdout.readline().strip() == "writing"
    for sig in signals:
        proc.send_signal(sig)
    go.touch()
    code = proc.wait(timeout=120)
    assert leftovers(path.parent) == []
    if len(signals) == 1:  # held, then delivered: the file is complete and the process still dies
        assert code == -signal.SIGTERM
        assert path.read_text() == "complete"
    else:  # the second one aborts: nothing written
        assert code != 0
        assert not path.exists()
