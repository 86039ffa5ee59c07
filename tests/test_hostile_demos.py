"""gcm demos under hostile conditions: two writers, foreign, damaged or unproven staged files,
leftovers of a killed run, signals during the final write, seeds beyond the range. Every case
ends in a correct dataset or in one line and exit 2 (130 / 143 when interrupted)."""

from __future__ import annotations

import ast
import json
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from baselines.cli import main
from baselines.data import demos
from baselines.data.demos import SEED_MAX, check_seeds, make_demos
from baselines.data.demos_worker import EpisodeRecord
from baselines.planning.pipeline import PipelineConfig
from baselines.policies.expert import ExpertConfig

REPO = Path(__file__).resolve().parent.parent
ENV = "gcm_env/Open-v0"
KW = {"start_noise": 0.05}
EXPERT = ExpertConfig(
    pipeline=PipelineConfig(time_limit=None, max_iterations=20_000, neb_iters=2, shortcut_iters=50)
)
ID = "gcm/hostile-v0"
CHEAP = ["--max-iterations", "20000", "--neb-iters", "2", "--workers", "1", "-q"]


def run(root: Path, **kwargs):
    """Seeds 100, 101, 102 of Open-v0 into ``ROOT/gcm/hostile-v0``."""
    return make_demos(ENV, episodes=3, dataset_id=ID, seed=100, root=root, env_kwargs=KW,
                      expert=EXPERT, workers=1, **kwargs)  # fmt: skip


def staging_of(root: Path) -> Path:
    return root / ".gcm-demos-staging" / ID


def one_line(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


@pytest.fixture(scope="module")
def staged(tmp_path_factory) -> Path:
    """A staging folder interrupted after its first episode (seed 100): manifest, lock, one
    episode file. Tests copy it."""
    root = tmp_path_factory.mktemp("staged")

    def stop(rec, done, total):
        raise KeyboardInterrupt

    summary = run(root, on_episode=stop)
    assert summary.interrupted and summary.episodes == 1
    folder = staging_of(root)
    assert sorted(p.name for p in folder.iterdir()) == [
        "episode_000000.npz",
        "lock",
        "manifest.json",
    ]
    return folder


def copy_of(staged: Path, root: Path) -> Path:
    folder = staging_of(root)
    shutil.copytree(staged, folder)
    return folder


def identity(folder: Path, seed: int) -> dict:
    manifest = json.loads((folder / "manifest.json").read_text())
    return {"seed": seed, "run": demos._digest(manifest)}


# ----------------------------------------------------------------------------- resume


def test_a_resume_adopts_only_this_runs_episodes(staged, tmp_path, monkeypatch):
    """The issue's case: a stray episode of seed 2 must not end up as this run's third one."""
    folder = copy_of(staged, tmp_path)
    (folder / "episode_000001.npz").write_bytes(b"")  # empty (a killed writer)
    stray = EpisodeRecord.load(folder / "episode_000000.npz")
    stray.seed = 2
    stray.save(folder / "episode_000002.npz", {"seed": 2, "run": "another run"})
    (folder / ".build-killed").mkdir()  # a build killed half-way (SIGKILL)
    (folder / ".build-killed" / "junk").write_text("x")
    (folder / ".episode_000001.x1y2.npz").write_bytes(b"half")  # a save killed half-way
    from baselines.data import parallel

    seen = []
    real = parallel.run_tasks

    def spy(*args, **kwargs):
        seen.append(kwargs.get("initializer"))
        return real(*args, **kwargs)

    monkeypatch.setattr(parallel, "run_tasks", spy)
    notes: list[str] = []
    summary = run(tmp_path, on_note=notes.append)
    assert seen == [demos.warm_up]  # the workers are warmed by the initializer
    assert summary.resumed == 1 and summary.kept == 3 and summary.notes == notes
    assert len(notes) == 2
    assert "episode_000001.npz: damaged" in notes[0] and "seed 101" in notes[0]
    assert "episode_000002.npz: not this run's episode" in notes[1] and "seed 102" in notes[1]
    meta = json.loads((tmp_path / ID / "data" / "metadata.json").read_text())["gcm_env"]
    assert [f["seed"] for f in meta["episode_flags"]] == [100, 101, 102]
    assert meta["code_digest"] == demos.code_digest()
    assert not (tmp_path / ".gcm-demos-staging").exists()  # lock, leftovers and all


def test_a_staging_folder_without_manifest_is_never_resumed(staged, tmp_path, capsys):
    folder = copy_of(staged, tmp_path)
    (folder / "manifest.json").unlink()
    with pytest.raises(ValueError, match="no manifest.json: nothing in it can be shown"):
        run(tmp_path)
    argv = ["demos", ENV, "--episodes", "3", "--seed", "100", "--dataset-id", ID]
    assert main([*argv, "--root", str(tmp_path), *CHEAP]) == 2
    assert str(folder) in one_line(capsys.readouterr().err)
    assert (folder / "episode_000000.npz").exists()  # left as found
    assert not (tmp_path / ID).exists()


@pytest.mark.parametrize(
    "text, says",
    [
        ("", "not a gcm demos manifest"),
        ("{", "not a gcm demos manifest"),
        ("[1, 2]", "not a gcm demos manifest"),
        (b"\xff\xfe", "not a gcm demos manifest"),
        ("code", "made by other code"),
        ("seed", r"with other settings \(seed\)"),
    ],
)
def test_a_foreign_or_damaged_manifest_is_refused(staged, tmp_path, text, says):
    folder = copy_of(staged, tmp_path)
    manifest = folder / "manifest.json"
    if text == "code":
        doc = json.loads(manifest.read_text())
        manifest.write_text(json.dumps({**doc, "code_digest": "0123456789abcdef"}))
    elif text == "seed":
        manifest.write_text(json.dumps({**json.loads(manifest.read_text()), "seed": 7}))
    elif isinstance(text, bytes):
        manifest.write_bytes(text)
    else:
        manifest.write_text(text)
    with pytest.raises(ValueError, match=says) as info:
        run(tmp_path)
    assert "\n" not in str(info.value)
    assert (folder / "episode_000000.npz").exists()


def _variants(good: Path, tmp: Path) -> dict[str, Path]:
    """Hostile stand-ins for a staged episode file."""
    data = good.read_bytes()
    out: dict[str, Path] = {}

    def put(name: str, content: bytes) -> None:
        out[name] = tmp / f"{name}.npz"
        out[name].write_bytes(content)

    put("empty", b"")
    put("random", np.random.default_rng(5).bytes(4096))
    put("truncated", data[: len(data) // 2])
    put("text", b"episode 0 was fine, trust me\n")
    with np.load(good) as z:
        arrays = {k: z[k] for k in z.files}
    np.save(tmp / "npy.npy", arrays["actions"])
    out["npy"] = tmp / "npy.npy"
    np.savez(tmp / "no_identity.npz", **{k: v for k, v in arrays.items() if k != "_identity"})
    out["no_identity"] = tmp / "no_identity.npz"
    np.savez(tmp / "pickled.npz", **{**arrays, "actions": np.array([object()], dtype=object)})
    out["pickled"] = tmp / "pickled.npz"
    np.savez(tmp / "short.npz", **{**arrays, "actions": arrays["actions"][:-1]})
    out["short"] = tmp / "short.npz"
    np.savez(tmp / "no_end.npz", **{**arrays, "terminations": np.zeros_like(arrays["terminations"]),
             "truncations": np.zeros_like(arrays["truncations"])})  # fmt: skip
    out["no_end"] = tmp / "no_end.npz"
    scalars = {**json.loads(str(arrays["_scalars"])), "success": "yes"}
    np.savez(tmp / "bad_scalar.npz", **{**arrays, "_scalars": np.asarray(json.dumps(scalars))})
    out["bad_scalar"] = tmp / "bad_scalar.npz"
    (tmp / "folder.npz").mkdir()
    out["folder"] = tmp / "folder.npz"
    (tmp / "link.npz").symlink_to(good)
    out["link"] = tmp / "link.npz"
    return out


def test_a_damaged_or_foreign_episode_file_is_named_in_a_few_words(staged, tmp_path):
    good = staged / "episode_000000.npz"
    ident = identity(staged, 100)
    assert EpisodeRecord.load(good, identity=ident).seed == 100
    with pytest.raises(ValueError, match="^not this run's episode"):
        EpisodeRecord.load(good, identity={**ident, "run": "another run"})
    with pytest.raises(ValueError, match="^not this run's episode"):
        EpisodeRecord.load(good, identity={**ident, "seed": 101})
    for name, path in _variants(good, tmp_path).items():
        with pytest.raises(ValueError) as info:
            EpisodeRecord.load(path, identity=ident)
        msg = str(info.value)
        assert "\n" not in msg and len(msg) < 80, (name, msg)


# ----------------------------------------------------------------------------- one writer

HOLDER = """
import sys
from pathlib import Path
from baselines.data.demos import _writer_lock
with _writer_lock(Path(sys.argv[1]), "gcm/hostile-v0", Path(sys.argv[2])):
    print("locked", flush=True)
    sys.stdin.read()
"""


def test_a_second_writer_is_refused_before_any_work(staged, tmp_path, capsys):
    folder = copy_of(staged, tmp_path)
    (folder / ".build-live").mkdir()  # the live writer's build: must survive
    holder = subprocess.Popen(
        [sys.executable, "-c", HOLDER, str(folder), str(tmp_path)],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, cwd=REPO,
    )  # fmt: skip
    try:
        assert holder.stdout.readline().strip() == "locked"
        argv = ["demos", ENV, "--episodes", "3", "--seed", "100", "--dataset-id", ID]
        assert main([*argv, "--root", str(tmp_path), *CHEAP]) == 2
        line = one_line(capsys.readouterr().err)
        assert line.endswith(
            f"dataset {ID} under {tmp_path} is being written by another gcm demos "
            f"(pid {holder.pid})"
        )
        with pytest.raises(ValueError, match="being written by another"):
            run(tmp_path, on_episode=pytest.fail)  # no episode runs
    finally:
        holder.communicate("")  # the holder ends: its lock goes with it
    assert sorted(p.name for p in folder.iterdir()) == [
        ".build-live", "episode_000000.npz", "lock", "manifest.json"
    ]  # fmt: skip
    with demos._writer_lock(folder, ID, tmp_path):  # free again
        pass


def test_refused_runs_leave_no_staging_folder(tmp_path):
    (tmp_path / ID).mkdir(parents=True)  # the dataset exists
    with pytest.raises(ValueError, match="already exists"):
        run(tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["gcm"]


# ----------------------------------------------------------------------------- signals


def test_signals_during_the_run_and_the_final_write_end_in_one_line(tmp_path, monkeypatch, capsys):
    argv = ["demos", ENV, "--episodes", "1", "--seed", "4", "--dataset-id", "gcm/sig-v0",
            "--root", str(tmp_path), *CHEAP]  # fmt: skip
    save, write = EpisodeRecord.save, demos._write_per_robot
    handler = signal.getsignal(signal.SIGTERM)

    def save_then_term(self, *args):
        save(self, *args)
        signal.raise_signal(signal.SIGTERM)

    monkeypatch.setattr(EpisodeRecord, "save", save_then_term)
    assert main(argv) == 143  # SIGTERM while the episodes run
    assert "interrupted (SIGTERM) after 1 of 1 episodes" in one_line(capsys.readouterr().err)
    monkeypatch.setattr(EpisodeRecord, "save", save)

    def term_in_write(*args):
        signal.raise_signal(signal.SIGTERM)
        write(*args)

    def ctrl_c_in_write(*args):
        write(*args)
        raise KeyboardInterrupt

    for patch, code, name in ((term_in_write, 143, "SIGTERM"), (ctrl_c_in_write, 130, "SIGINT")):
        monkeypatch.setattr(demos, "_write_per_robot", patch)
        assert main(argv) == code
        assert f"interrupted ({name})" in one_line(capsys.readouterr().err)
        assert not (tmp_path / "gcm/sig-v0").exists()
        assert not [p for p in tmp_path.rglob(".build-*")]  # nothing half-written is left
        assert signal.getsignal(signal.SIGTERM) is handler  # given back
    monkeypatch.setattr(demos, "_write_per_robot", write)
    assert main(argv) == 0
    assert "1 resumed" in capsys.readouterr().out
    assert (tmp_path / "gcm/sig-v0" / "per_robot.npz").exists()


# ----------------------------------------------------------------------------- seeds


def test_seeds_beyond_the_range_are_refused_up_front(tmp_path, capsys):
    check_seeds(SEED_MAX, 1)
    check_seeds(SEED_MAX - 1, 2)
    with pytest.raises(ValueError, match="beyond the seed range"):
        check_seeds(SEED_MAX, 2)
    with pytest.raises(ValueError, match="beyond the seed range"):  # no int64 wrap-around
        check_seeds(np.int64(SEED_MAX), np.int64(2))
    with pytest.raises(ValueError, match="whole number"):
        check_seeds(1.5, 2)
    base = ["demos", ENV, "--dataset-id", "gcm/seed-v0", "--root", str(tmp_path), *CHEAP]
    assert main([*base, "--episodes", "2", "--seed", "9223372036854775807"]) == 2
    assert "use --seed <= 9223372036854775806" in one_line(capsys.readouterr().err)
    assert main([*base, "--episodes", "1", "--seed", "9223372036854775808"]) == 2
    one_line(capsys.readouterr().err)
    with pytest.raises(ValueError, match="beyond the seed range"):
        make_demos(ENV, episodes=3, dataset_id="gcm/seed-v0", seed=SEED_MAX - 1, root=tmp_path)
    assert list(tmp_path.iterdir()) == []


# ----------------------------------------------------------------------------- no import circle


def test_the_worker_imports_no_dataset_code_and_runs_nothing_on_import():
    tree = ast.parse((REPO / "baselines/data/demos_worker.py").read_text())
    imported = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    imported |= {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    assert not {m for m in imported if m and m.startswith("baselines.data")}
    code = "import baselines.data.demos_worker as w; print(len(w._ENVS))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO,
                         env={**os.environ, "PYTHONPATH": str(REPO)})  # fmt: skip
    assert out.returncode == 0 and out.stdout.strip() == "0", out.stderr  # no episode ran
