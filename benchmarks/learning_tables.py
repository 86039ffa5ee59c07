"""The per-fleet-size table of docs/learning.md ("One policy for any fleet size"), regenerated
from ``models/`` with the current code.

Each row is one policy, evaluated by :func:`baselines.data.evaluate.evaluate` (the ``gcm
evaluate`` protocol) on ``gcm_env/RandomForest-v1`` with ``start_noise=0.1`` and
``generator_kwargs={n_robots: N}`` for every fleet size N, on the same seeds (``--env`` names
another id, such as ``gcm_env/Forest-v1`` or ``gcm_env/Academic-v1``: one table at that
scenario's own fleet size, ``--sizes`` unused; maps the policies never trained on):

* ``expert``: the planner expert; ``teacher``: the ``predictive-field`` controller;
  ``teacher-escape``: ``predictive-escape`` (the detour teacher that calls the planner when the
  fleet stalls);
* ``deepsets``: ``models/bc_mpc_per_robot_randomforest_ring_r16`` (the per-robot network with
  pooled neighbour slots, trained on 4 robots);
* ``graph``: ``models/graph_bc_randomforest_detour3`` (the graph policy, mixed fleets), and
  ``graph+shield``: the same behind :class:`baselines.policies.shield.Shield`;
* ``graph-near``: ``models/graph_bc_randomforest_near`` (the graph policy continued with
  ``task_config.near_goal_range``, the goal offset in metres), and ``graph-near+shield``;
* ``graph-near2``: ``models/graph_bc_randomforest_near2`` (``graph-near`` after 12 more DAgger
  rounds), ``graph-near2+shield`` and ``graph-near2+brake``;
* ``graph-unsafe4``: ``models/graph_bc_randomforest_unsafe4`` (the same 12 rounds with
  ``--dagger-unsafe-copies 4``), and ``graph-unsafe4+brake``;
* ``graph-escape3``: ``models/graph_bc_randomforest_escape3`` (``graph-near`` continued with the
  ``predictive-escape`` teacher at 3 robots), and ``graph-escape3+brake``;
* ``local``: ``models/graph_bc_randomforest_local_detour`` (the fully local variant, trained and run
  with ``task_config.local_only``), and ``local+shield``: the same behind the shield (the shield
  itself reads the true state, as it does for ``graph+shield``);
* ``graph+brake``, ``graph-near+brake``, ``local+brake``: the same policies behind the shield's
  ``"brake"`` check (the action for one step, then braking to a stop) instead of its default
  ``"hold"`` (the action held for 8 steps);
* ``graph-near+dither``, ``graph-near2+dither``, ``local+dither`` and their ``+brake`` rows: the
  policy with random pushes on the robots that have stalled
  (:class:`~baselines.policies.dither.StallDither`, standard deviation :data:`DITHER`), alone and
  behind the ``"brake"`` shield, which checks the pushed command; the table gives the share of
  steps with a push. ``graph-near+dither-grow`` and its ``+brake`` row: the push grows with a
  robot's run of stalled steps, up to 3 times :data:`DITHER` (:data:`DITHER_GROW`);
  ``graph-near+dither-hold`` and ``local+dither-hold``: the growing push with each draw kept for
  10 steps (:data:`DITHER_HOLD`), and their ``+brake`` rows, where a push the shield refuses is
  withdrawn if the policy's own action is safe (:data:`DITHER_HOLD_WITHDRAW`; the table counts
  those steps apart from the shield's replacements);
* ``graph-near+dither-grow+brake-cmd`` and ``local+dither-grow+brake-cmd``: the growing push
  behind ``brake`` with the shield's replacement chosen nearest the unsafe action itself
  (:data:`BRAKE_CMD`) instead of nearest the goal; ``graph-near+dither-hold+brake-cmd``: the
  held push, withdrawn where refused, behind the same shield;
* ``graph-w64``: ``models/graph_bc_randomforest_near_w64`` (``graph-near`` distilled into a
  graph network of width 64, whose shielded episodes take 0.5-0.8 times the compute), and
  ``graph-w64+dither-grow+brake-cmd``;
* ``graph-selfshield``: ``models/graph_bc_randomforest_selfshield`` (``graph-near`` continued
  with DAgger labels from itself behind the ``-cmd`` shield, ``train/bc.py --teacher-shield``),
  with ``+dither-grow`` and ``+dither-grow+brake-cmd``; ``graph-selfshield-margin`` and its
  ``+dither-grow+brake-cmd`` row: ``models/graph_bc_randomforest_selfshield_margin``, the same
  recipe with the teacher's shield stricter on ``lambda2`` (``lambda2_margin: 0.3``).

``--density D`` generates forests of D obstacles per square metre instead of the generator's
0.06 (the graph policies trained on 0.04, 0.06 and 0.08): a result is read back only for the
env kwargs it ran with, so rows of two densities never mix in one table.

``--policy ROW=SPEC`` points a row at another policy (a folder, a ``policy.pt`` or a controller
name) for this run, e.g. ``--policy graph=runs/graph_bc`` to score a new run beside the shipped
rows.

A saved policy runs with the ``task_config`` it was trained with (its ``meta.env_kwargs``); the
privileged rows take the graph policy's. Every result is written to ``OUT/n{N}/{row}.json``
(the ``gcm evaluate --json`` document, with the row's policy spec) and skipped on a rerun with
the same seeds and the same policy, so an interrupted run resumes (``--cached`` only tabulates
what is there). The Markdown tables go to stdout and ``OUT/table.md``, headed by the commit the
code ran at (``+ uncommitted changes`` when the tree differs from it) and the load::

    PYTHONPATH=. .venv/bin/python benchmarks/learning_tables.py --seeds 2000000-2000099 \\
        --expert-seeds 2000000-2000019 --sizes 3,4,6,8,10 --out out/learning_tables

``--expert-seeds`` runs the planner expert on fewer seeds (its planning at every reset costs
seconds per episode): its row says how many, and the compute column compares medians.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any, NamedTuple

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run as a script from anywhere

from benchmarks.common import command_line, write_json  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
ENV_ID = "gcm_env/RandomForest-v1"
GRAPH = "models/graph_bc_randomforest_detour3"
LOCAL = "models/graph_bc_randomforest_local_detour"
NEAR = "models/graph_bc_randomforest_near"
NEAR2 = "models/graph_bc_randomforest_near2"
UNSAFE4 = "models/graph_bc_randomforest_unsafe4"
ESCAPE3 = "models/graph_bc_randomforest_escape3"
NARROW = "models/graph_bc_randomforest_near_w64"
SELFSHIELD = "models/graph_bc_randomforest_selfshield"
SELFSHIELD_MARGIN = "models/graph_bc_randomforest_selfshield_margin"
#: The stalled robots' push of the ``+dither`` rows (its standard deviation; the
#: :class:`~baselines.policies.dither.StallDither` defaults otherwise).
DITHER = 0.2
#: The growing push of the ``+dither-grow`` rows: from :data:`DITHER` up to 3 times it.
DITHER_GROW = {"sigma": DITHER, "growth": 3.0}
#: The held push of the ``+dither-hold`` rows: the growing push, each draw kept for 10 steps.
DITHER_HOLD = {**DITHER_GROW, "hold": 10}
#: The same behind the shield, a push it refuses withdrawn where the policy's own action is safe.
DITHER_HOLD_WITHDRAW = {**DITHER_HOLD, "withdraw": True}
#: The ``brake`` check replacing an unsafe action by the safe alternative nearest to it (the
#: ``-cmd`` rows) instead of the one whose fleet ends nearest the goal.
BRAKE_CMD = {"mode": "brake", "choice": "command"}


class Row(NamedTuple):
    """One row of the table: the policy, the shield's check (False: none; ``"hold"`` or
    ``"brake"``, or the :class:`~baselines.policies.shield.Shield` settings) and the stalled
    robots' push (None: none; a standard deviation, or the
    :class:`~baselines.policies.dither.StallDither` keyword arguments)."""

    spec: str
    shield: bool | str | dict[str, str] = False
    dither: float | dict[str, float] | None = None


ROWS: dict[str, Row] = {
    "expert": Row("expert", False),
    "teacher": Row("predictive-field", False),
    "teacher-escape": Row("predictive-escape", False),
    "deepsets": Row("models/bc_mpc_per_robot_randomforest_ring_r16", False),
    "graph": Row(GRAPH, False),
    "graph+shield": Row(GRAPH, "hold"),
    "graph+brake": Row(GRAPH, "brake"),
    "graph-near": Row(NEAR, False),
    "graph-near+shield": Row(NEAR, "hold"),
    "graph-near+dither": Row(NEAR, False, DITHER),
    "graph-near+brake": Row(NEAR, "brake"),
    "graph-near+dither+brake": Row(NEAR, "brake", DITHER),
    "graph-near+dither-grow": Row(NEAR, False, DITHER_GROW),
    "graph-near+dither-grow+brake": Row(NEAR, "brake", DITHER_GROW),
    "graph-near+dither-grow+brake-cmd": Row(NEAR, BRAKE_CMD, DITHER_GROW),
    "graph-near+dither-hold": Row(NEAR, False, DITHER_HOLD),
    "graph-near+dither-hold+brake": Row(NEAR, "brake", DITHER_HOLD_WITHDRAW),
    "graph-near+dither-hold+brake-cmd": Row(NEAR, BRAKE_CMD, DITHER_HOLD_WITHDRAW),
    "graph-near2": Row(NEAR2, False),
    "graph-near2+shield": Row(NEAR2, "hold"),
    "graph-near2+dither": Row(NEAR2, False, DITHER),
    "graph-near2+brake": Row(NEAR2, "brake"),
    "graph-near2+dither+brake": Row(NEAR2, "brake", DITHER),
    "graph-unsafe4": Row(UNSAFE4, False),
    "graph-unsafe4+brake": Row(UNSAFE4, "brake"),
    "graph-escape3": Row(ESCAPE3, False),
    "graph-escape3+brake": Row(ESCAPE3, "brake"),
    "graph-w64": Row(NARROW, False),
    "graph-w64+dither-grow+brake-cmd": Row(NARROW, BRAKE_CMD, DITHER_GROW),
    "graph-selfshield": Row(SELFSHIELD, False),
    "graph-selfshield+dither-grow": Row(SELFSHIELD, False, DITHER_GROW),
    "graph-selfshield+dither-grow+brake-cmd": Row(SELFSHIELD, BRAKE_CMD, DITHER_GROW),
    "graph-selfshield-margin": Row(SELFSHIELD_MARGIN, False),
    "graph-selfshield-margin+dither-grow+brake-cmd": Row(SELFSHIELD_MARGIN, BRAKE_CMD, DITHER_GROW),
    "local": Row(LOCAL, False),
    "local+shield": Row(LOCAL, "hold"),
    "local+brake": Row(LOCAL, "brake"),
    "local+dither": Row(LOCAL, False, DITHER),
    "local+dither+brake": Row(LOCAL, "brake", DITHER),
    "local+dither-grow+brake-cmd": Row(LOCAL, BRAKE_CMD, DITHER_GROW),
    "local+dither-hold": Row(LOCAL, False, DITHER_HOLD),
    "local+dither-hold+brake": Row(LOCAL, "brake", DITHER_HOLD_WITHDRAW),
}


def parse_overrides(items: list[str]) -> dict[str, Row]:
    """The rows with ``--policy ROW=SPEC`` applied (the row keeps its shield and dither)."""
    rows = dict(ROWS)
    for item in items:
        name, sep, spec = item.partition("=")
        if not sep or not spec or name not in ROWS:
            raise SystemExit(
                f"learning_tables: --policy must be ROW=SPEC with ROW one of {list(ROWS)}, "
                f"got {item!r}"
            )
        rows[name] = ROWS[name]._replace(spec=spec)
    return rows


def parse_seeds(text: str) -> list[int]:
    """``"A-B"`` (inclusive) or ``"A,B,C"``; one clear error otherwise."""
    try:
        if "-" in text:
            a, b = (int(v) for v in text.split("-"))
            seeds = list(range(a, b + 1))
        else:
            seeds = [int(v) for v in text.split(",")]
    except ValueError:
        seeds = []
    if not seeds or min(seeds) < 0:
        raise SystemExit(f"learning_tables: --seeds must be A-B or A,B,...; got {text!r}")
    return seeds


def commit() -> str:
    """The commit the code runs at, ``+ uncommitted changes`` when the tree differs from it."""

    def git(*args: str) -> str:
        done = subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True)
        return done.stdout.strip() if done.returncode == 0 else ""

    head = git("rev-parse", "--short=12", "HEAD") or "unknown"
    dirty = git("status", "--porcelain", "--untracked-files=no")
    return head + (" + uncommitted changes" if dirty else "")


def _path(spec: str) -> Path:
    """Where a saved policy's spec points (relative specs are read from the repository)."""
    return Path(spec) if Path(spec).is_absolute() else ROOT / spec


def policy_task_config(spec: str) -> dict[str, Any]:
    """The ``task_config`` a saved policy was trained with (``{}`` for a named policy)."""
    path = _path(spec)
    if not path.exists():
        return {}
    from baselines.policies.policy_nets import load_policy_file

    _, meta = load_policy_file(path / "policy.pt" if path.is_dir() else path)
    return dict((meta.get("env_kwargs") or {}).get("task_config") or {})


def privileged_task_config() -> dict[str, Any]:
    """The ``task_config`` of the rows that are not saved policies: the graph policy's."""
    return policy_task_config(GRAPH) or {"rays": "ring"}


def env_kwargs_for(
    spec: str, n: int | None, fallback: dict[str, Any], density: float | None = None
) -> dict[str, Any]:
    """``gymnasium.make`` kwargs of one row at fleet size ``n`` (None: the scenario's own), in
    forests of ``density`` obstacles per square metre (None: the generator's default)."""
    task = policy_task_config(spec) or fallback
    kwargs: dict[str, Any] = {"start_noise": 0.1}
    if n is not None:
        kwargs["generator_kwargs"] = {"n_robots": n}
        if density is not None:
            kwargs["generator_kwargs"]["density"] = float(density)
    if task:
        kwargs["task_config"] = task
    return kwargs


def run_row(
    name: str,
    n: int | None,
    seeds: list[int],
    out: Path,
    fallback: dict,
    cached: bool = False,
    env_id: str = ENV_ID,
    rows: dict[str, Row] | None = None,
    density: float | None = None,
) -> dict | None:
    """The evaluation document of one row and fleet size (from ``out`` if already there for the
    same seeds, policy and env kwargs; with ``cached``, None when it is not). ``n`` None:
    ``env_id``'s own fleet (a fixed scenario). ``rows``: the row table (default :data:`ROWS`).
    ``density``: the generated forests' (None: the generator's default)."""
    from baselines.data.evaluate import evaluate
    from baselines.policies.controllers import CONTROLLERS

    spec, shield, dither = (rows or ROWS)[name]
    kwargs = env_kwargs_for(spec, n, fallback, density)
    folder = out / (f"n{n}" if n is not None else env_id.split("/")[-1])
    path = folder / f"{name.replace('+', '_')}.json"
    if path.is_file():
        doc = json.loads(path.read_text())
        same = doc.get("spec") == spec and _shield_of(doc) == shield
        same = same and doc.get("dither") == dither
        # the env it ran on: a result in another density's forests is not this row's
        # (documents that do not say ran at the generator's default)
        same = same and (
            doc["env_kwargs"] == json.loads(json.dumps(kwargs))
            if "env_kwargs" in doc
            else density is None
        )
        if same and [r["seed"] for r in doc["episodes"]] == seeds:
            return doc
    if cached:
        return None
    named = spec == "expert" or spec in CONTROLLERS
    if not named and not _path(spec).exists():
        print(f"learning_tables: {spec} is missing, row {name!r} left out", file=sys.stderr)
        return None
    policy = spec if named else str(_path(spec))
    doc = evaluate(policy, env_id, seeds, kwargs, shield=shield, dither=dither)
    doc["row"], doc["spec"], doc["shield"], doc["dither"] = name, spec, shield, dither
    write_json(path, doc)
    return doc


def _shield_of(doc: dict) -> bool | str | dict[str, str]:
    """The shield a result was evaluated behind (documents written before the shield had modes
    carry no ``"shield"``: theirs was ``"hold"`` where they have a ``shield_rate``)."""
    if "shield" in doc:
        return doc["shield"]
    return "hold" if "shield_rate" in doc["summary"] else False


def _pct(x: float) -> str:
    return f"{100 * x:.0f} %"


def table(n: int | str, docs: dict[str, dict]) -> str:
    """The Markdown table of one fleet size (or, for a fixed scenario, its env id); each row
    names the policy its document was evaluated with."""
    expert = docs.get("expert")
    expert_ms = expert["summary"]["compute_s_median"] * 1e3 if expert else None
    title = (
        f"**{n}** (its own fleet; a map never trained on)"
        if isinstance(n, str)
        else (f"**{n} robots**" + (" (never trained on)" if n not in (3, 4, 6, 8) else ""))
    )
    lines = [
        title,
        "",
        "| policy | episodes | success [95 % CI] | violations (by cause) | shield acts, % of "
        "steps | pushes withdrawn, % of steps | pushes, % of steps | compute / episode, ms "
        "(median) | of the expert's |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    if not docs:
        lines.append("| (no row evaluated at this size) | | | | | | | | |")
    for name, doc in docs.items():
        s = doc["summary"]
        lo, hi = s["success_ci95"]
        causes = ", ".join(f"{k} {v}" for k, v in s["violations_by_cause"].items()) or "-"
        ms = s["compute_s_median"] * 1e3
        share = "-"
        if expert_ms and ms > 0 and name != "expert":  # 1/k when cheaper, k x when dearer
            share = f"1/{expert_ms / ms:.0f}" if ms <= expert_ms else f"{ms / expert_ms:.1f} x"
        shield, withdrawn, pushes = (
            f"{100 * s[key]:.1f}" if key in s else "-"
            for key in ("shield_rate", "fallback_rate", "dither_rate")
        )
        lines.append(
            f"| {name} (`{doc['spec']}`) | {s['episodes']} | {_pct(s['success_rate'])} "
            f"[{_pct(lo)}, {_pct(hi)}] | {_pct(s['violation_rate'])} ({causes}) | {shield} "
            f"| {withdrawn} | {pushes} | {ms:.1f} | {share} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seeds", default="2000000-2000099", help="A-B (inclusive) or A,B,...")
    p.add_argument(
        "--expert-seeds",
        default="",
        help="seeds of the expert row alone (the costly one: planning at every reset), e.g. the "
        "first 20 of --seeds; default: --seeds",
    )
    p.add_argument("--sizes", default="3,4,6,8,10", help="fleet sizes, comma-separated")
    p.add_argument("--rows", default=",".join(ROWS), help=f"rows, from {', '.join(ROWS)}")
    p.add_argument(
        "--density",
        type=float,
        default=None,
        help="obstacles per square metre of the generated forests (default: the generator's, "
        "0.06; the graph policies trained on 0.04-0.08)",
    )
    p.add_argument("--out", default="out/learning_tables", help="folder of the results")
    p.add_argument(
        "--env",
        default=ENV_ID,
        help=f"env id (default {ENV_ID}; another id: its own fleet, --sizes unused)",
    )
    p.add_argument(
        "--cached", action="store_true", help="only tabulate the results already in --out"
    )
    p.add_argument(
        "--policy",
        action="append",
        default=[],
        metavar="ROW=SPEC",
        help="point a row at another policy (repeatable), e.g. graph=runs/graph_bc",
    )
    args = p.parse_args(argv)
    seeds = parse_seeds(args.seeds)
    expert_seeds = parse_seeds(args.expert_seeds) if args.expert_seeds else seeds
    try:
        sizes = [int(v) for v in args.sizes.split(",")]
    except ValueError:
        raise SystemExit(f"learning_tables: --sizes must be integers, got {args.sizes!r}") from None
    rows = [r.strip() for r in args.rows.split(",")]
    unknown = [r for r in rows if r not in ROWS]
    if unknown or any(n < 2 for n in sizes):
        raise SystemExit(
            f"learning_tables: unknown rows {unknown} (known: {list(ROWS)}) or a fleet size < 2"
            f" in {sizes}"
        )
    generated = args.env == ENV_ID
    if args.density is not None and not (generated and 0.0 < args.density < float("inf")):
        raise SystemExit(
            f"learning_tables: --density must be a positive number of obstacles per square "
            f"metre, for {ENV_ID} only; got {args.density} with --env {args.env}"
        )
    table_rows = parse_overrides(args.policy)
    out = Path(args.out)
    fallback = privileged_task_config()
    head = commit()
    load0 = os.getloadavg()[0]
    sections = []
    for n in sizes if generated else [None]:
        docs = {}
        for name in rows:
            row_seeds = expert_seeds if name == "expert" else seeds
            doc = run_row(
                name, n, row_seeds, out, fallback, args.cached, args.env, table_rows, args.density
            )
            if doc is not None:
                docs[name] = doc
                s = doc["summary"]
                print(f"n={n} {name}: success {s['success_rate']:.2f}", file=sys.stderr)
        sections.append(table(n if n is not None else args.env, docs))
    text = (
        f"Commit {head}; {len(seeds)} seeds ({args.seeds}"
        + (f"; the expert {len(expert_seeds)}: {args.expert_seeds}" if args.expert_seeds else "")
        + f"), `{args.env}`, `start_noise=0.1`"
        + (f", density {args.density:g}" if args.density is not None and generated else "")
        + "; load "
        f"{load0:.1f} at start, {os.getloadavg()[0]:.1f} at end.\n"
        f"`{command_line('learning_tables.py', argv)}`\n\n" + "\n\n".join(sections) + "\n"
    )
    out.mkdir(parents=True, exist_ok=True)
    from gcm_env.atomic import atomic_write_text

    atomic_write_text(out / "table.md", text)
    print(text)


if __name__ == "__main__":
    main()
