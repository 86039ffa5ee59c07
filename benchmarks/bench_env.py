"""Environment throughput: gcm_env next to MPE2 and VMAS, in one run.

Measures fleet-steps per second (one step of one whole fleet or one multi-agent env = 1) with
random actions and a reset whenever an episode ends:

1. the single Gymnasium env ``gcm_env/Academic-v1`` (4 robots; ``--env-id`` picks another
   kinematic id) next to MPE2's newest ``simple_spread`` (``simple_spread_v4`` in mpe2 1.2,
   ``_v3`` before; the version that ran is printed)
   (PettingZoo parallel API, continuous actions), run twice: with as many agents as our fleet
   and ``max_cycles`` equal to our ``max_episode_steps``, and at its defaults (N=3,
   ``max_cycles=25``). Target: at least 3x the faster of the two.
2. the native vector env ``gymnasium.make_vec("gcm_env/Academic-v1", num_envs=1024,
   vectorization_mode="vector_entry_point")`` (autoreset) next to VMAS ``navigation`` (4 agents)
   at 1024 envs on the CPU (torch), run with torch's default threads and with one thread (on a
   shared machine the default often loses). VMAS envs only end when every agent reaches its
   goal, which random actions never do, so VMAS pays no resets while ours do. Target: at least
   the faster VMAS setting.

3. with ``--fleet-sizes 16 32 64`` (issue 18): per fleet size N, a generated forest
   (``generate_forest(1, n_robots=N)``, density 0.06) as ``gcm_env/GCM-v1`` through the native
   vector env (``--fleet-envs`` fleets, autoreset) and through the PettingZoo parallel env (one
   fleet, reset when it ends), next to VMAS ``navigation`` with ``n_agents=N`` and as many envs
   on the CPU (its best torch-thread setting; its spawning square grown as sqrt(N / 4), the
   default density). Figures in robot-steps per second (fleet-steps x
   N). Target: the vector env at least 2x VMAS at 32 robots, same batch.

Random actions are uniform in each action space. By default (``--sampler pool``) they are drawn
up front from a seeded generator and cycled, so the figures measure the environments and not
Gymnasium's ``Box.sample`` (about 30 us a call, once per agent for MPE2); ``--sampler space``
calls ``action_space.sample()`` every step (torch.rand for VMAS), as a naive random agent does.
Each measurement runs a short warm-up, then steps for ``--seconds`` of wall time; ``--rounds``
interleaved rounds are run and each figure is the best of its rounds. The headline figures are
the ratios to the peers measured in the same run; the machine (platform, CPU, cores, load
average, versions) is printed with the absolute figures, which are only comparable within one
run. Peers that are not installed (``pip install -e ".[bench]"``) are reported as
missing, not faked.

Usage::

    python benchmarks/bench_env.py [--seconds 3] [--rounds 2] [--num-envs 1024] [--json OUT]
    python benchmarks/bench_env.py --profile   # cProfile of the single and vector envs
    python benchmarks/bench_env.py --fleet-sizes 16 32 64 [--fleet-envs 256]
"""

from __future__ import annotations

import argparse
import cProfile
import io
import itertools
import json
import os
import platform
import pstats
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.common import write_json  # noqa: E402 - after the path set-up above
from benchmarks.machine import machine  # noqa: E402

ENV_ID = "gcm_env/Academic-v1"  # --env-id


@dataclass
class Result:
    """One throughput figure."""

    name: str
    fleet_steps_per_s: float
    steps: int  # calls to step()
    fleets_per_step: int
    seconds: float
    note: str = ""


def _timed(step: Callable[[], None], fleets: int, seconds: float, warmup: int) -> tuple[int, float]:
    for _ in range(warmup):
        step()
    n, t0 = 0, time.perf_counter()
    while True:
        step()
        n += 1
        if n % 8 == 0 and time.perf_counter() - t0 >= seconds:
            break
    return n, time.perf_counter() - t0


def _sampler(space, seed: int, sampler: str, pool: int = 256) -> Callable[[], np.ndarray]:
    """Random actions from a Box ``space``: ``"space"`` calls ``space.sample()`` each time;
    ``"pool"`` cycles through ``pool`` actions drawn up front (uniform in the bounds), so the
    timing measures the env and not Gymnasium's sampler (~30 us a call)."""
    if sampler == "space":
        space.seed(seed)
        return space.sample
    rng = np.random.default_rng(seed)
    low, high = np.broadcast_to(space.low, space.shape), np.broadcast_to(space.high, space.shape)
    draws = rng.uniform(low, high, size=(pool,) + space.shape).astype(space.dtype)
    it = itertools.cycle(list(draws))
    return it.__next__


# ----------------------------------------------------------------------------- gcm_env


def bench_gcm_single(
    seconds: float, seed: int = 0, sampler: str = "pool"
) -> tuple[Result, int, int]:
    """Single env with random actions: the result, max_episode_steps and the fleet size."""
    import gymnasium as gym

    import gcm_env  # noqa: F401  (registers the ids)

    env = gym.make(ENV_ID)
    max_steps = int(env.spec.max_episode_steps or 0) if env.spec else 0
    env.reset(seed=seed)
    sample, step, reset = _sampler(env.action_space, seed, sampler), env.step, env.reset

    def one() -> None:
        _, _, terminated, truncated, _ = step(sample())
        if terminated or truncated:
            reset()

    n, dt = _timed(one, 1, seconds, warmup=50)
    env.close()
    n_robots = env.unwrapped.scenario.n_robots
    note = f"{n_robots} robots, max_episode_steps={max_steps}"
    return Result(f"gcm_env {ENV_ID} (single)", n / dt, n, 1, dt, note), max_steps, n_robots


def bench_gcm_vector(seconds: float, num_envs: int, seed: int = 0, sampler: str = "pool") -> Result:
    import gymnasium as gym

    import gcm_env  # noqa: F401

    envs = gym.make_vec(ENV_ID, num_envs=num_envs, vectorization_mode="vector_entry_point")
    envs.reset(seed=seed)
    sample, step = _sampler(envs.action_space, seed, sampler, pool=16), envs.step

    def one() -> None:
        step(sample())  # autoreset inside the vector env

    n, dt = _timed(one, num_envs, seconds, warmup=3)
    envs.close()
    return Result(f"gcm_env {ENV_ID} (vector)", n * num_envs / dt, n, num_envs, dt, "autoreset")


def _time_parallel(env, seconds: float, seed: int, sampler: str, warmup: int) -> tuple[int, float]:
    """Steps and seconds of a PettingZoo parallel env under random actions, reset when every
    agent is done; the env is closed after."""
    env.reset(seed=seed)
    samplers = {
        a: _sampler(env.action_space(a), seed + i, sampler)
        for i, a in enumerate(env.possible_agents)
    }

    def one() -> None:
        env.step({a: samplers[a]() for a in env.agents})
        if not env.agents:
            env.reset()

    n, dt = _timed(one, 1, seconds, warmup=warmup)
    env.close()
    return n, dt


def _forest_scenario(n_robots: int):
    from gcm_env.generate import generate_forest

    return generate_forest(1, n_robots=n_robots)


def bench_gcm_vector_fleet(
    seconds: float, n_robots: int, num_envs: int, seed: int = 0, sampler: str = "pool"
) -> Result:
    """The native vector env on a generated forest of ``n_robots`` (``gcm_env/GCM-v1``)."""
    import gymnasium as gym

    import gcm_env  # noqa: F401

    envs = gym.make_vec(
        "gcm_env/GCM-v1",
        num_envs=num_envs,
        vectorization_mode="vector_entry_point",
        scenario=_forest_scenario(n_robots),
    )
    envs.reset(seed=seed)
    sample, step = _sampler(envs.action_space, seed, sampler, pool=16), envs.step
    n, dt = _timed(lambda: step(sample()), num_envs, seconds, warmup=3)
    envs.close()
    note = f"{n_robots} robots, {num_envs} fleets, autoreset"
    return Result(f"gcm_env vector, forest N={n_robots}", n * num_envs / dt, n, num_envs, dt, note)


def bench_gcm_parallel_fleet(
    seconds: float, n_robots: int, seed: int = 0, sampler: str = "pool"
) -> Result:
    """The PettingZoo parallel env (one fleet) on the same forest."""
    import gcm_env

    env = gcm_env.parallel_env(scenario=_forest_scenario(n_robots), task_version=1)
    n, dt = _time_parallel(env, seconds, seed, sampler, warmup=10)
    return Result(f"gcm_env parallel, forest N={n_robots}", n / dt, n, 1, dt, f"{n_robots} agents")


# ----------------------------------------------------------------------------- peers


def simple_spread_module():
    """MPE2's newest ``simple_spread_vN`` module (mpe2 1.2 ships ``_v4``, older ones ``_v3``)
    and its name; ``ImportError`` when mpe2 has none."""
    import importlib
    import pkgutil

    import mpe2

    found = [m.name for m in pkgutil.iter_modules(mpe2.__path__)]
    names = sorted(
        (n for n in found if n.startswith("simple_spread_v")),
        key=lambda n: int(n.rsplit("_v", 1)[1]),
    )
    if not names:
        raise ImportError("mpe2 has no simple_spread module", name="mpe2.simple_spread")
    return importlib.import_module(f"mpe2.{names[-1]}"), names[-1]


def _version(dist: str) -> str:
    """The installed version of a distribution, or ``"missing"``."""
    from importlib import metadata

    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return "missing"


def bench_mpe2(
    seconds: float, n_agents: int, max_cycles: int, seed: int = 0, sampler: str = "pool"
) -> Result:
    module, name = simple_spread_module()
    env = module.parallel_env(N=n_agents, max_cycles=max_cycles, continuous_actions=True)
    n, dt = _time_parallel(env, seconds, seed, sampler, warmup=50)
    note = f"N={n_agents} agents, continuous actions, max_cycles={max_cycles}"
    return Result(f"MPE2 {_version('mpe2')} {name} (parallel)", n / dt, n, 1, dt, note)


def bench_vmas(
    seconds: float,
    num_envs: int,
    seed: int = 0,
    threads: int = 0,
    sampler: str = "pool",
    n_agents: int | None = None,
) -> Result:
    """VMAS navigation on the CPU; ``threads`` > 0 sets torch's intra-op threads;
    ``n_agents`` (default: navigation's own, 4)."""
    import torch
    import vmas

    if threads > 0:
        torch.set_num_threads(threads)
    extra: dict = {}
    if n_agents is not None:
        # navigation spawns agents and goals by rejection in a 2 x 2 m square (4 agents): grown
        # with the fleet (same density), or 32 agents take minutes to place
        side = max(1.0, float(np.sqrt(n_agents / 4.0)))
        extra = {"n_agents": n_agents, "world_spawning_x": side, "world_spawning_y": side}
    env = vmas.make_env(
        "navigation", num_envs=num_envs, device="cpu", continuous_actions=True, seed=seed, **extra
    )
    env.reset()
    gen = torch.Generator().manual_seed(seed)
    shapes = [(num_envs, int(np.prod(s.shape))) for s in env.action_space]

    def draw() -> list:
        return [torch.rand(s, generator=gen) * 2 - 1 for s in shapes]

    pool = itertools.cycle([draw() for _ in range(16)]) if sampler == "pool" else None

    def one() -> None:
        _, _, dones, _ = env.step(next(pool) if pool is not None else draw())
        if dones.any():
            for i in torch.nonzero(dones).flatten().tolist():
                env.reset_at(i)

    n, dt = _timed(one, num_envs, seconds, warmup=3)
    note = f"{env.n_agents} agents, device=cpu, torch threads={torch.get_num_threads()}"
    return Result("VMAS navigation (vectorised)", n * num_envs / dt, n, num_envs, dt, note)


def _try(fn: Callable[[], Result], name: str) -> Result:
    try:
        return fn()
    except ImportError as e:
        return Result(
            name, float("nan"), 0, 0, 0.0, f"not installed ({e.name}): pip install -e '.[bench]'"
        )


# ----------------------------------------------------------------------------- report


def machine_info() -> dict[str, object]:
    """Platform, CPU model, core count, load average and package versions."""
    dists = ("numpy", "numba", "gymnasium", "pettingzoo", "pymunk", "mpe2", "vmas", "torch")
    versions = {d: _version(d) for d in dists}
    info: dict[str, object] = machine(platform.processor() or "")
    info["loadavg"] = [round(x, 2) for x in os.getloadavg()]
    info["versions"] = versions
    return info


def _ratio(a: Result, b: Result) -> float:
    return a.fleet_steps_per_s / b.fleet_steps_per_s if b.fleet_steps_per_s > 0 else float("nan")


def _profile(seconds: float, num_envs: int) -> None:
    for label, fn in (
        ("single env", lambda: bench_gcm_single(seconds)),
        ("vector env", lambda: bench_gcm_vector(seconds, num_envs)),
    ):
        prof = cProfile.Profile()
        prof.enable()
        fn()
        prof.disable()
        out = io.StringIO()
        pstats.Stats(prof, stream=out).sort_stats("tottime").print_stats(25)
        print(f"===== cProfile: {label} (sorted by own time) =====")
        print(out.getvalue())


def main(argv: list[str] | None = None) -> int:
    global ENV_ID
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=3.0, help="wall time per measurement (s)")
    ap.add_argument("--num-envs", type=int, default=1024, help="fleets in the vector benchmarks")
    ap.add_argument(
        "--sampler",
        choices=("pool", "space"),
        default="pool",
        help="random actions: a pool drawn up front (env cost only) or action_space.sample()",
    )
    ap.add_argument("--rounds", type=int, default=2, help="rounds; each figure is the best")
    ap.add_argument("--json", type=Path, default=None, help="also write the results here")
    ap.add_argument("--profile", action="store_true", help="cProfile our envs instead")
    ap.add_argument("--env-id", default="gcm_env/Academic-v1", help="our env (a kinematic id)")
    ap.add_argument(
        "--fleet-sizes", type=int, nargs="+", default=None, help="the fleet-size table instead"
    )
    ap.add_argument("--fleet-envs", type=int, default=256, help="batch of the fleet-size table")
    args = ap.parse_args(argv)
    ENV_ID = args.env_id
    if args.profile:
        _profile(args.seconds, args.num_envs)
        return 0
    if args.fleet_sizes:
        return fleet_size_table(args)

    info = machine_info()
    secs, nenv, smp = args.seconds, args.num_envs, args.sampler
    _, max_steps, n_robots = bench_gcm_single(0.2)  # warm-up (numba compilation)
    try:
        import torch

        threads = sorted({int(torch.get_num_threads()), 1}, reverse=True)
    except ImportError:
        threads = [1]
    runs: dict[str, Callable[[], Result]] = {
        "single": lambda: bench_gcm_single(secs, sampler=smp)[0],
        f"mpe2 N={n_robots}": lambda: bench_mpe2(secs, n_robots, max_steps or 25, sampler=smp),
        "mpe2 N=3": lambda: bench_mpe2(secs, 3, 25, sampler=smp),  # simple_spread's defaults
        "vector": lambda: bench_gcm_vector(secs, nenv, sampler=smp),
    }
    for t in threads:  # torch's default (one per core) and a single thread
        runs[f"vmas threads={t}"] = lambda t=t: bench_vmas(secs, nenv, threads=t, sampler=smp)
    best: dict[str, Result] = {}
    for _ in range(max(1, args.rounds)):  # interleaved rounds, so load drift hits all alike
        for key, fn in runs.items():
            peer = key.split()[0]
            r = _try(fn, {"mpe2": "MPE2 simple_spread", "vmas": "VMAS navigation"}.get(peer, key))
            if key not in best or r.fleet_steps_per_s > best[key].fleet_steps_per_s:
                best[key] = r
    info["loadavg_after"] = [round(x, 2) for x in os.getloadavg()]

    print("machine:", json.dumps(info))
    print(f"best of {args.rounds} rounds of {secs:g} s each; random actions: {smp}")
    print(f"{'environment':40s} {'fleet-steps/s':>14s} {'steps':>8s} {'fleets':>7s}  note")
    for r in best.values():
        rate = f"{r.fleet_steps_per_s:14,.0f}"
        print(f"{r.name:40s} {rate} {r.steps:8d} {r.fleets_per_step:7d}  {r.note}")

    def fastest(prefix: str) -> Result:
        rs = [r for k, r in best.items() if k.startswith(prefix)]
        return max(rs, key=lambda r: np.nan_to_num(r.fleet_steps_per_s, nan=-1.0))

    ratios = {}
    for label, ours, peer, target in (
        ("single env / MPE2 simple_spread", best["single"], fastest("mpe2"), 3.0),
        ("vector env / VMAS navigation", best["vector"], fastest("vmas"), 1.0),
    ):
        r = _ratio(ours, peer)
        ratios[label] = r
        verdict = "met" if r >= target else "MISSED"
        print(f"{label:32s} {r:6.2f}x vs its fastest setting: {peer.name}, {peer.note}")
        print(f"{'':32s} target >= {target:g}x: {verdict}")
    if args.json is not None:
        info["sampler"] = smp
        payload = {"machine": info, "results": [asdict(r) for r in best.values()],
                   "ratios": ratios}  # fmt: skip
        write_json(args.json, payload, indent=2)
    return 0


def fleet_size_table(args) -> int:
    """``--fleet-sizes``: our vector and PettingZoo envs beside VMAS navigation, per fleet size."""
    info = machine_info()
    secs, b, smp = args.seconds, args.fleet_envs, args.sampler
    try:
        import torch

        threads = sorted({int(torch.get_num_threads()), 1}, reverse=True)
    except ImportError:
        threads = [1]
    bench_gcm_vector_fleet(0.2, 4, 4)  # warm-up (numba compilation)
    rows = []
    print("machine:", json.dumps(info))
    print(f"best of {args.rounds} rounds of {secs:g} s each; batch {b}; robot-steps per second")
    print(
        f"{'robots':>6} {'vector env':>12} {'PettingZoo':>12} {'VMAS nav':>12} {'vector/VMAS':>12}"
    )
    for n in args.fleet_sizes:
        runs: dict[str, Callable[[], Result]] = {
            "vector": lambda n=n: bench_gcm_vector_fleet(secs, n, b, sampler=smp),
            "parallel": lambda n=n: bench_gcm_parallel_fleet(secs, n, sampler=smp),
        }
        for t in threads:
            runs[f"vmas threads={t}"] = lambda n=n, t=t: bench_vmas(
                secs, b, threads=t, sampler=smp, n_agents=n
            )
        best: dict[str, Result] = {}
        for _ in range(max(1, args.rounds)):
            for key, fn in runs.items():
                r = _try(fn, "VMAS navigation" if key.startswith("vmas") else key)
                if key not in best or r.fleet_steps_per_s > best[key].fleet_steps_per_s:
                    best[key] = r
        vm = max(
            (r for k, r in best.items() if k.startswith("vmas")),
            key=lambda r: np.nan_to_num(r.fleet_steps_per_s, nan=-1.0),
        )
        row = {
            "robots": n,
            "vector": best["vector"].fleet_steps_per_s * n,
            "parallel": best["parallel"].fleet_steps_per_s * n,
            "vmas": vm.fleet_steps_per_s * n,
            "vmas_note": vm.note,
        }
        row["vector_over_vmas"] = row["vector"] / row["vmas"] if row["vmas"] > 0 else float("nan")
        rows.append(row)
        print(
            f"{n:>6} {row['vector']:>12,.0f} {row['parallel']:>12,.0f} {row['vmas']:>12,.0f} "
            f"{row['vector_over_vmas']:>11.2f}x  ({vm.note})"
        )
    info["loadavg_after"] = [round(x, 2) for x in os.getloadavg()]
    print("load average after:", info["loadavg_after"])
    if args.json is not None:
        write_json(args.json, {"machine": info, "batch": b, "rows": rows}, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
