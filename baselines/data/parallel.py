"""Run independent tasks in parallel: local processes or Ray, one process per task.

The one parallel backend of ``gcm demos`` and ``gcm bench``. Each task runs in a process of its
own, so a task that overruns its ``timeout_s`` is killed from outside (a planner stuck in
compiled code cannot be interrupted from inside), and a task that crashes the interpreter cannot
take the others with it. Results come back as tasks complete, in any order, tagged with the
task's index::

    for i, result in run_tasks(solve_one, tasks, workers=2, timeout_s=30):
        if isinstance(result, (TaskError, TaskTimeout)):
            ...

``fn`` must be a picklable top-level function of one argument (a task). Local processes are
started with the ``forkserver`` context where the platform has it (``spawn`` elsewhere): no
fork of a parent that holds threads or a Ray connection. ``initializer`` (a top-level function
of no argument, e.g. a warm-up that loads compiled kernels) runs once per process before its
first task: locally in the fork server, so that every task's process starts warm (in the task's
own process when the server was already running, or with ``spawn``), and once per Ray worker.
Ctrl-C (KeyboardInterrupt in the caller) or closing the iterator early kills every running
task and leaves no process behind; a worker whose parent is killed outright (``kill``: no
clean-up runs) ends itself as soon as the parent's sentinel pipe closes.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import threading
import time
import traceback
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from multiprocessing.connection import wait as wait_ready
from typing import Any

__all__ = ["TaskError", "TaskTimeout", "restart_clock", "run_tasks"]

_CONN: Any = None  # in a local worker process: the pipe to the parent
_INITIALIZED: set[str] = set()  # the initializers this process has run (forked children inherit)
#: Read by the fork server when it starts (``baselines.data.forkserver_init``): initializer names.
INIT_ENV = "GCM_RUN_TASKS_INIT"


@dataclass(frozen=True)
class TaskError:
    """A task raised (or its process died): what would have been printed.

    Attributes:
        type: exception class name (``"ProcessDied"`` when the process exited without a result).
        message: ``str(exception)``.
        traceback: the formatted traceback text of the worker.
    """

    type: str
    message: str
    traceback: str = ""

    def __str__(self) -> str:
        return f"{self.type}: {self.message}"


@dataclass(frozen=True)
class TaskTimeout:
    """A task ran past ``timeout_s`` seconds and was killed from outside."""

    timeout_s: float

    def __str__(self) -> str:
        return f"timed out after {self.timeout_s:g} s"


def _error_of(exc: BaseException) -> TaskError:
    text = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
    return TaskError(type(exc).__name__, str(exc), text)


def _guarded(fn: Callable[[Any], Any], task: Any) -> Any:
    """Run ``fn(task)``; an exception becomes a :class:`TaskError` (a value, not a crash)."""
    try:
        return fn(task)
    except Exception as exc:  # noqa: BLE001 - every failure of a task is reported, none kills the run
        return _error_of(exc)


def _name(fn: Callable[..., Any]) -> str:
    return f"{fn.__module__}:{fn.__qualname__}"


def ensure_initialized(initializer: Callable[[], Any] | None) -> bool:
    """Run ``initializer`` unless this process already did; True when it ran now."""
    if initializer is None or _name(initializer) in _INITIALIZED:
        return False
    initializer()
    _INITIALIZED.add(_name(initializer))
    return True


def initialize_from_env() -> None:
    """In the fork server: run the initializers named in :data:`INIT_ENV`.

    A failure is left for the task's own process to report (it runs the initializer again): an
    exception here would take the fork server, and every later task, down with it.
    """
    import importlib

    for name in filter(None, os.environ.get(INIT_ENV, "").split(",")):
        module, _, qualname = name.partition(":")
        try:
            fn: Any = importlib.import_module(module)
            for part in qualname.split("."):
                fn = getattr(fn, part)
            ensure_initialized(fn)
        except Exception:  # noqa: BLE001, S112 - see the docstring
            continue


def _guarded_init(initializer: Callable[[], Any] | None, fn: Callable[[Any], Any], task: Any):
    """:func:`_guarded` after the process's initializer (Ray workers)."""
    try:
        ensure_initialized(initializer)
    except Exception as exc:  # noqa: BLE001 - the task's error, as any other
        return _error_of(exc)
    return _guarded(fn, task)


def restart_clock() -> None:
    """Called inside a task: its ``timeout_s`` counts again from now.

    A task calls it when its set-up (imports, building a problem) is done, so that a loaded
    machine's slow set-up does not eat the budget of the timed part; the set-up itself is still
    bounded by ``timeout_s``. Local processes only: a no-op under Ray (and outside a worker),
    where the timeout counts from the task's submission.
    """
    if _CONN is not None:
        _CONN.send(("clock", None))


def _exit_with_parent(sentinel: Any, exit_: Callable[[int], Any] = os._exit) -> None:
    """A worker's watchdog: end the process once its parent is gone (``sentinel``, the parent's
    end of a pipe, then reads EOF). A parent killed by a signal (``kill``, ``pkill -f``) runs
    no clean-up, and its tasks would run on as orphans."""
    wait_ready([sentinel])
    exit_(1)


def _child(fn: Callable[[Any], Any], task: Any, conn: Any, initializer: Any = None) -> None:
    global _CONN
    # The parent owns Ctrl-C: it kills the children, so they must not die half-way on their own.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    parent = mp.parent_process()
    if parent is not None and parent.sentinel is not None:
        threading.Thread(target=_exit_with_parent, args=(parent.sentinel,), daemon=True).start()
    _CONN = conn
    try:
        if ensure_initialized(initializer):
            restart_clock()  # the warm-up is set-up: the task's budget starts after it
        result = _guarded(fn, task)
    except Exception as exc:  # noqa: BLE001 - a failed initializer is the task's error
        result = _error_of(exc)
    try:
        conn.send(("result", result))
    except Exception as exc:  # noqa: BLE001 - an unpicklable result is the task's error
        conn.send(("result", _error_of(exc)))
    conn.close()


def _context() -> mp.context.BaseContext:
    method = "forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn"
    return mp.get_context(method)


def _kill(proc: mp.process.BaseProcess) -> None:
    # A task that made itself a process group (gcm bench's runs) goes with whatever it started:
    # an orphan would hold the caller's pipes open. ESRCH: no such group, nothing to do.
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except (OSError, TypeError):
        pass
    if proc.is_alive():
        proc.kill()
    proc.join()


def _start_forkserver(ctx: Any, fn: Callable[[Any], Any], initializer: Any) -> None:
    """Children fork from a server that already imported fn's module (numpy, numba, ...) and ran
    the initializer; both are ignored when the server is already running."""
    preload = [m for m in (fn.__module__,) if m != "__main__"]
    if initializer is None or initializer.__module__ == "__main__":
        ctx.set_forkserver_preload(preload)
        return
    ctx.set_forkserver_preload([*preload, "baselines.data.forkserver_init"])
    from multiprocessing import forkserver

    previous = os.environ.get(INIT_ENV)
    os.environ[INIT_ENV] = _name(initializer)  # the server inherits the environment at start
    try:
        forkserver.ensure_running()
    finally:
        if previous is None:
            os.environ.pop(INIT_ENV, None)
        else:
            os.environ[INIT_ENV] = previous


def _run_local(
    fn: Callable[[Any], Any],
    tasks: Sequence,
    workers: int,
    timeout_s: float | None,
    initializer: Callable[[], Any] | None = None,
) -> Iterator[tuple[int, Any]]:
    ctx = _context()
    if ctx.get_start_method() == "forkserver":
        _start_forkserver(ctx, fn, initializer)
    pending = list(range(len(tasks)))[::-1]  # pop() takes the lowest index first
    running: dict[Any, tuple[int, mp.process.BaseProcess, float]] = {}  # conn -> (i, proc, t0)
    try:
        while pending or running:
            while pending and len(running) < workers:
                i = pending.pop()
                recv, send = ctx.Pipe(duplex=False)
                args = (fn, tasks[i], send, initializer)
                proc = ctx.Process(target=_child, args=args, daemon=True)
                proc.start()
                send.close()  # the child holds the only writer: EOF when it dies
                running[recv] = (i, proc, time.monotonic())
            wait_s = None
            if timeout_s is not None:
                first_deadline = min(t0 for _, _, t0 in running.values()) + timeout_s
                wait_s = max(0.0, first_deadline - time.monotonic())
            ready = wait_ready(list(running), timeout=wait_s)
            for conn in ready:
                i, proc, _ = running.pop(conn)
                try:
                    kind, result = conn.recv()
                    if kind == "clock":  # restart_clock() in the task
                        running[conn] = (i, proc, time.monotonic())
                        continue
                except (EOFError, OSError):
                    proc.join()
                    result = TaskError(
                        "ProcessDied", f"task {i}: worker exited with code {proc.exitcode}"
                    )
                conn.close()
                _kill(proc)
                yield i, result
            if timeout_s is not None:
                now = time.monotonic()
                for conn, (i, proc, t0) in list(running.items()):
                    if now - t0 >= timeout_s:
                        del running[conn]
                        _kill(proc)
                        conn.close()
                        yield i, TaskTimeout(timeout_s)
    finally:  # Ctrl-C, an error in the caller, or the caller closed the iterator
        for conn, (_, proc, _) in running.items():
            _kill(proc)
            conn.close()


def _run_ray(
    fn: Callable[[Any], Any],
    tasks: Sequence,
    workers: int | None,
    timeout_s: float | None,
    address: str | None,
    initializer: Callable[[], Any] | None = None,
) -> Iterator[tuple[int, Any]]:
    try:
        import ray
    except ImportError as exc:
        raise RuntimeError("the Ray backend needs ray: pip install 'gcm-env[rl]'") from exc
    started = False
    if not ray.is_initialized():
        kwargs = {}
        if address is None:  # a local Ray: its workers import fn's module as this process does
            path = [os.getcwd(), *os.environ.get("PYTHONPATH", "").split(os.pathsep)]
            env = {"PYTHONPATH": os.pathsep.join(filter(None, path))}
            kwargs["runtime_env"] = {"env_vars": env}
        ray.init(address=address, include_dashboard=False, log_to_driver=False, **kwargs)
        started = True
    remote = ray.remote(max_retries=0)(_guarded_init)
    if workers is None:
        workers = max(1, int(ray.cluster_resources().get("CPU", 1)))
    pending = list(range(len(tasks)))[::-1]
    running: dict[Any, tuple[int, float]] = {}  # ObjectRef -> (i, t0)
    try:
        while pending or running:
            while pending and len(running) < workers:
                i = pending.pop()
                running[remote.remote(initializer, fn, tasks[i])] = (i, time.monotonic())
            wait_s = None
            if timeout_s is not None:
                first_deadline = min(t0 for _, t0 in running.values()) + timeout_s
                wait_s = max(0.0, first_deadline - time.monotonic())
            ready, _ = ray.wait(list(running), num_returns=1, timeout=wait_s)
            for ref in ready:
                i, _ = running.pop(ref)
                try:
                    result = ray.get(ref)
                except Exception as exc:  # noqa: BLE001 - a dead worker is the task's error
                    result = _error_of(exc)
                yield i, result
            if timeout_s is not None:
                now = time.monotonic()
                for ref, (i, t0) in list(running.items()):
                    if now - t0 >= timeout_s:
                        del running[ref]
                        ray.cancel(ref, force=True)  # kills the worker process
                        yield i, TaskTimeout(timeout_s)
    finally:
        for ref in running:
            ray.cancel(ref, force=True)
        if started:
            ray.shutdown()


def run_tasks(
    fn: Callable[[Any], Any],
    tasks: Sequence,
    *,
    workers: int | None = None,
    ray: str | bool | None = None,
    timeout_s: float | None = None,
    initializer: Callable[[], Any] | None = None,
) -> Iterator[tuple[int, Any]]:
    """Run ``fn(task)`` for every task in parallel; yield ``(task_index, result)`` as they end.

    Args:
        fn: a picklable top-level function of one task.
        tasks: the tasks (each picklable).
        workers: tasks running at once; ``None``: ``os.cpu_count()`` locally, the cluster's CPUs
            with Ray.
        ray: ``None``/``False``: local processes; ``True`` or ``""``: ``ray.init()`` (an
            already initialised Ray is used as it is); ``"ADDRESS"``:
            ``ray.init(address=ADDRESS)``.
        timeout_s: wall-clock seconds a task may run before it is killed; ``None``: no limit.
            Locally it counts again once an initializer that ran in the task's process is done.
        initializer: a picklable top-level function of no argument, run once per process before
            its first task (see the module's docstring); its failure is that task's
            :class:`TaskError`.

    Yields:
        ``(index into tasks, result)``; the result is ``fn``'s return value, a
        :class:`TaskError` when the task raised or its process died, or a :class:`TaskTimeout`.

    Raises:
        ValueError: ``workers`` < 1 or ``timeout_s`` <= 0.
    """
    if workers is not None and workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if timeout_s is not None and not timeout_s > 0:
        raise ValueError(f"timeout_s must be > 0, got {timeout_s}")
    if ray is None or ray is False:
        return _run_local(fn, tasks, workers or os.cpu_count() or 1, timeout_s, initializer)
    address = None if ray is True or ray == "" else str(ray)
    return _run_ray(fn, tasks, workers, timeout_s, address, initializer)
