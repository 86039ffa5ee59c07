"""baselines.data.parallel: same results with 1 and 2 workers and with Ray; hangs and errors
reported."""

from __future__ import annotations

import os
import threading
import time

import numpy as np
import pytest

from baselines.data.parallel import (
    TaskError,
    TaskTimeout,
    _exit_with_parent,
    restart_clock,
    run_tasks,
)


def seeded_sum(seed: int) -> float:
    """A deterministic task: the result depends only on the seed."""
    return float(np.random.default_rng(seed).standard_normal(1000).sum())


def sleepy(seconds: float) -> str:
    time.sleep(seconds)
    return f"slept {seconds}"


def fails_on_odd(i: int) -> int:
    if i % 2:
        raise ValueError(f"odd task {i}")
    return i


def own_pid(_: int) -> int:
    return os.getpid()


def dies(_: int) -> None:
    os._exit(7)


def collect(*args, **kwargs) -> dict:
    return dict(run_tasks(*args, **kwargs))


TASKS = list(range(6))
EXPECTED = {i: seeded_sum(i) for i in TASKS}


@pytest.mark.parametrize("workers", [1, 2])
def test_local_results_do_not_depend_on_workers(workers):
    assert collect(seeded_sum, TASKS, workers=workers) == EXPECTED


def test_each_task_in_its_own_process():
    pids = collect(own_pid, [0, 1, 2], workers=2)
    assert len(set(pids.values())) == 3 and os.getpid() not in pids.values()


def test_hanging_task_is_killed_and_the_others_finish():
    # generous timeout: the quick tasks' process start must fit it on a loaded machine
    t0 = time.monotonic()
    out = collect(sleepy, [600.0, 0.0, 0.0], workers=2, timeout_s=8.0)
    assert out[0] == TaskTimeout(8.0)
    assert out[1] == out[2] == "slept 0.0"
    assert time.monotonic() - t0 < 500  # killed, not waited for (600 s)


def set_up_then_work(seconds: float) -> str:
    time.sleep(seconds)  # the set-up
    restart_clock()
    time.sleep(seconds)  # the timed part
    return "done"


@pytest.mark.slow
def test_restart_clock_gives_the_timed_part_its_whole_budget():
    # each part fits the timeout with seconds to spare (process start), both together do not
    assert collect(set_up_then_work, [4.0], workers=1, timeout_s=7.0) == {0: "done"}


def test_exception_is_reported_not_raised():
    out = collect(fails_on_odd, [0, 1, 2, 3], workers=2)
    assert out[0] == 0 and out[2] == 2
    for i in (1, 3):
        assert isinstance(out[i], TaskError)
        assert out[i].type == "ValueError" and out[i].message == f"odd task {i}"
        assert "fails_on_odd" in out[i].traceback


def test_dead_process_is_an_error():
    out = collect(dies, [0], workers=1)
    assert isinstance(out[0], TaskError) and "code 7" in out[0].message


def pid_then_sleep(task: tuple[str, float]) -> None:
    path, seconds = task
    with open(path, "w") as f:
        f.write(str(os.getpid()))
    time.sleep(seconds)


def test_closing_the_iterator_kills_running_tasks(tmp_path):
    files = [str(tmp_path / f"{i}.pid") for i in range(3)]
    it = run_tasks(pid_then_sleep, [(files[0], 0.0), (files[1], 60.0), (files[2], 60.0)], workers=3)
    assert next(it)[0] == 0
    for _ in range(600):  # the sleepers have started (bounded poll, not a speed assumption)
        if all(os.path.exists(f) and open(f).read() for f in files[1:]):
            break
        time.sleep(0.1)
    pids = [int(open(f).read()) for f in files[1:]]
    it.close()  # what Ctrl-C in the caller does too (the generator's finally)
    for pid in pids:
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)


def test_bad_arguments():
    with pytest.raises(ValueError, match="workers"):
        run_tasks(seeded_sum, TASKS, workers=0)
    with pytest.raises(ValueError, match="timeout_s"):
        run_tasks(seeded_sum, TASKS, timeout_s=0)


@pytest.fixture(scope="module")
def local_ray():
    ray = pytest.importorskip("ray")
    # Ray's workers import this test module by name: give them its folder.
    here = os.path.dirname(os.path.abspath(__file__))
    path = os.pathsep.join([here, os.environ.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    ray.init(
        num_cpus=2,
        include_dashboard=False,
        log_to_driver=False,
        runtime_env={"env_vars": {"PYTHONPATH": path}},
    )
    yield ray
    ray.shutdown()


@pytest.mark.slow
def test_ray_same_results_errors_and_timeouts(local_ray):
    assert collect(seeded_sum, TASKS, ray=True) == EXPECTED
    out = collect(fails_on_odd, [0, 1], ray=True)
    assert out[0] == 0 and isinstance(out[1], TaskError) and out[1].type == "ValueError"
    out = collect(sleepy, [600.0, 0.0], ray=True, workers=2, timeout_s=10.0)
    assert out[0] == TaskTimeout(10.0) and out[1] == "slept 0.0"


def test_a_worker_ends_itself_once_its_parent_is_gone():
    """The watchdog of every local worker returns to exit as soon as the parent's sentinel pipe
    reads EOF (what a parent killed by a signal leaves), and not before."""
    r, w = os.pipe()
    calls: list[int] = []
    watchdog = threading.Thread(target=_exit_with_parent, args=(r,), kwargs={"exit_": calls.append})
    watchdog.start()
    watchdog.join(0.05)
    assert watchdog.is_alive() and calls == []  # parent alive: the worker runs on
    os.close(w)  # the parent dies: its end of the pipe closes
    watchdog.join()
    assert calls == [1]
    os.close(r)


# ----------------------------------------------------------------------------- initializer

_WARM: list[int] = []  # pids of the processes that ran warm() (inherited by forked children)


def warm() -> None:
    _WARM.append(os.getpid())


def warm_and_own_pid(_: int) -> tuple[list[int], int]:
    return list(_WARM), os.getpid()


def cold() -> None:
    raise RuntimeError("no warm-up today")


def test_the_initializer_runs_once_per_process_before_its_first_task():
    out = collect(warm_and_own_pid, [0, 1, 2], workers=2, initializer=warm)
    for warmed, _ in out.values():
        # once: in the fork server (a fresh one) or, when it was already running, in the task's
        # own process; never twice, never skipped, never in this process
        assert len(warmed) == 1 and warmed[0] != os.getpid()
    assert _WARM == []


def test_a_fresh_fork_server_runs_the_initializer_once_for_every_task(tmp_path):
    """In a process of its own (this one's fork server may already run): every task is forked
    from the server that ran the warm-up, so no task runs it again."""
    import subprocess
    import sys

    here = os.path.dirname(os.path.abspath(__file__))
    code = (
        "from baselines.data.parallel import run_tasks\n"
        "import test_parallel as t\n"
        "if __name__ == '__main__':\n"
        "    out = dict(run_tasks(t.warm_and_own_pid, [0, 1, 2], workers=2, initializer=t.warm))\n"
        "    print(repr(sorted(out.values())))\n"
    )
    script = tmp_path / "fresh.py"
    script.write_text(code)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([here, os.getcwd()])}
    done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, env=env)
    assert done.returncode == 0, done.stderr
    rows = eval(done.stdout.strip())  # noqa: S307 - our own repr of ints
    servers = {tuple(warmed) for warmed, _ in rows}
    assert len(rows) == 3 and len(servers) == 1  # the same single warm-up for every task
    (server,) = servers
    assert len(server) == 1 and server[0] not in {pid for _, pid in rows}


def test_a_failing_initializer_is_the_task_s_error():
    out = collect(seeded_sum, [0, 1], workers=2, initializer=cold)
    for i in (0, 1):
        assert isinstance(out[i], TaskError) and out[i].message == "no warm-up today"


@pytest.mark.slow
def test_ray_runs_the_initializer_once_per_worker(local_ray):
    out = collect(warm_and_own_pid, [0, 1, 2, 3], ray=True, workers=2, initializer=warm)
    for warmed, pid in out.values():
        assert warmed == [pid]  # Ray reuses its workers: one warm-up each, in the worker
    out = collect(seeded_sum, [0], ray=True, initializer=cold)
    assert isinstance(out[0], TaskError) and out[0].message == "no warm-up today"
