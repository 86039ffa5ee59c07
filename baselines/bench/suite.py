"""The scenario suite of ``gcm bench``: shipped scenarios plus ``scenarios/suite/*.yaml``.

``scenarios/suite/`` holds generated forests of increasing density (``dense-*``, 4 robots),
fleets of 2 to 8 robots in the same kind of forest (``fleet-*``), forests of density 0.06 with
24, 32, 48 and 96 robots (``large-*``, suite ``large`` without the 96), a planar scenario
(``planar_open``), and ``enclosed``, whose goal is sealed in a box: valid start and goal, no
path, so every planner must report "no path". The generated files are made by
``python -m baselines.bench.suite`` from the seeds and sizes in :data:`GENERATED` (rerun it after
changing the generator; the files are committed so a sweep does not depend on it).

The shipped ``forest_hard`` (the paper's Fig. 7 layout) is suite ``hard``. A suite name
(``quick``, ``large``, ``hard``, ``full``) or a comma-separated list of scenario names or paths
selects the scenarios of a sweep (:func:`resolve_scenarios`).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from gcm_env.scenario import SCENARIO_DIR, list_scenarios, load_scenario, save_scenario

__all__ = ["GENERATED", "SUITE_DIR", "SUITES", "resolve_scenarios", "scenario_info"]

SUITE_DIR = SCENARIO_DIR / "suite"

# name -> keyword arguments of gcm_env.generate.generate_forest (20 x 20 x 5 m unless given)
GENERATED: dict[str, dict] = {
    **{f"dense-{d:g}": {"seed": 1, "density": d, "n_robots": 4} for d in (0.02, 0.04, 0.08)},
    **{f"fleet-{n}": {"seed": 2, "density": 0.03, "n_robots": n} for n in (2, 3, 4, 6, 8)},
    # issue 18's large fleets: `gcm generate forest --seed 1 --robots N` (density 0.06)
    **{f"large-{n}": {"seed": 1, "density": 0.06, "n_robots": n} for n in (24, 32, 48, 96)},
}
HANDWRITTEN = ("planar_open", "enclosed")

SUITES: dict[str, list[str]] = {
    "quick": ["open", "academic", "dense-0.02", "dense-0.08", "fleet-2", "fleet-8", "enclosed"],
    "large": ["large-24", "large-32", "large-48"],  # large-96 is in full only (slow)
    "hard": ["forest_hard"],  # the paper's Fig. 7 layout (gcm_env.forest_hard)
    "full": [
        *list_scenarios(),
        *GENERATED,
        *HANDWRITTEN,
    ],
}


def _path_of(name: str) -> str:
    p = SUITE_DIR / f"{name}.yaml"
    if p.is_file():
        return str(p)
    if name in list_scenarios():
        return str(SCENARIO_DIR / f"{name}.yaml")
    if Path(name).is_file():
        return str(Path(name).resolve())
    raise ValueError(
        f"unknown scenario {name!r}: not a suite scenario ({', '.join(SUITES['full'])}), nor a file"
    )


def resolve_scenarios(text: str) -> list[tuple[str, str]]:
    """``[(name, file), ...]`` of a suite name or a comma-separated list of names or paths.

    Raises:
        ValueError: an unknown name or a missing file (the message names it).
    """
    items = SUITES.get(text) or [t.strip() for t in str(text).split(",") if t.strip()]
    if not items:
        raise ValueError(f"no scenarios in {text!r}")
    out = []
    for item in items:
        path = _path_of(item)
        name = load_scenario(path).name  # also validates the file
        out.append((name, path))
    names = [n for n, _ in out]
    if len(set(names)) != len(names):
        raise ValueError(f"scenario names repeat in {text!r}: {names}")
    return out


def scenario_info(scenario) -> dict:
    """Fleet size, obstacle count and density (obstacles per m^2 of ground) of a scenario."""
    lo, hi = scenario.bounds.lo, scenario.bounds.hi
    area = float((hi[0] - lo[0]) * (hi[1] - lo[1]))
    n_obs = len(scenario.obstacles)
    return {
        "robots": scenario.n_robots,
        "obstacles": n_obs,
        "density": n_obs / area if area > 0 else 0.0,
        "planar": scenario.planar is not None,
    }


def write_generated(folder: Path = SUITE_DIR) -> list[Path]:
    """(Re)write the generated suite files; returns their paths."""
    from gcm_env.generate import generate_forest

    out = []
    for name, kwargs in GENERATED.items():
        s = generate_forest(
            kwargs["seed"], **{k: v for k, v in kwargs.items() if k != "seed"}, name=name
        )
        path = folder / f"{name}.yaml"
        save_scenario(s, path)
        out.append(path)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="write the generated scenarios of the bench suite")
    ap.add_argument("--out", type=Path, default=SUITE_DIR, help="folder (default scenarios/suite)")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    for p in write_generated(args.out):
        s = load_scenario(p)
        print(f"{p}: {s.n_robots} robots, {len(s.obstacles)} obstacles")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
