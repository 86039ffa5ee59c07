"""A read-only install with no writable home: numba's cache falls back to a temporary folder
instead of failing at import ("cannot cache function ...: no locator available")."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent

PROBE = (
    "import os, numpy as np, gcm_env, gcm_env.geometry as g; "
    "print(gcm_env.__file__); print(os.environ.get('NUMBA_CACHE_DIR')); "
    "print(g.aabb_gap(np.zeros(3), np.ones(3), 2.0, 1.0, 1.0, 2.0, 1.0, 1.0))"
)


def _namespaces_work() -> bool:
    if shutil.which("unshare") is None:
        return False
    return subprocess.run(["unshare", "-m", "true"], capture_output=True).returncode == 0


def _read_only_command(ro: Path) -> list[str] | None:
    """The probe run where ``ro`` cannot be written, or None when that cannot be arranged."""
    python = [sys.executable, "-c", PROBE]
    if os.geteuid() != 0:  # a plain user: permission bits are enough
        for p in [ro, *ro.rglob("*")]:
            p.chmod(0o555 if p.is_dir() else 0o444)
        return python
    if not _namespaces_work():  # root writes anywhere except on a read-only mount
        return None
    script = f'mount --bind "{ro}" "{ro}" && mount -o remount,bind,ro "{ro}" && exec "$@"'
    return ["unshare", "-m", "sh", "-c", script, "sh", *python]


def test_read_only_install_without_home_caches_in_the_temp_dir(tmp_path):
    ro = tmp_path / "site"
    shutil.copytree(REPO / "gcm_env", ro / "gcm_env", ignore=shutil.ignore_patterns("__pycache__"))
    (ro / "home").mkdir()
    temp = tmp_path / "tmp"
    temp.mkdir()
    cmd = _read_only_command(ro)
    if cmd is None:
        pytest.skip("running as root without mount namespaces: no way to make a read-only dir")
    env = {k: v for k, v in os.environ.items() if not k.startswith(("NUMBA_", "XDG_"))}
    env.update(PYTHONPATH=str(ro), HOME=str(ro / "home"), TMPDIR=str(temp))
    try:
        proc = subprocess.run(
            cmd, capture_output=True, text=True, env=env, cwd=tmp_path, timeout=300
        )
    finally:
        for p in [ro, *ro.rglob("*")]:
            p.chmod(0o755 if p.is_dir() else 0o644)
    assert proc.returncode == 0, proc.stderr[-2000:]
    where, cache, value = proc.stdout.split()[-3:]
    assert where == str(ro / "gcm_env" / "__init__.py")  # the read-only copy, not the checkout
    assert Path(cache).parent == temp and Path(cache).name.startswith("gcm-env-numba-")
    assert float(value) == 1.0  # the box [0, 1]^3 is 1 m from the point (2, 1, 1)
    assert list(Path(cache).rglob("*.nbi")), "numba wrote no cache index there"


def test_a_writable_checkout_keeps_numbas_own_choice():
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    proc = subprocess.run(
        [sys.executable, "-c", "import os, gcm_env; print(os.environ.get('NUMBA_CACHE_DIR'))"],
        capture_output=True,
        text=True,
        env=env,
        cwd=REPO,
        timeout=120,
    )
    assert proc.returncode == 0 and proc.stdout.split()[-1] == "None", proc.stderr
