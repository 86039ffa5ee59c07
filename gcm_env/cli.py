"""The ``gcm`` command line: list, inspect, draw and generate scenarios.

Subcommands (``gcm SUBCOMMAND --help`` for the options):

* ``gcm scenarios`` lists the scenarios shipped in ``scenarios/``.
* ``gcm inspect SCENARIO [--positions "x,y,z[,yaw];..."] [--config start|goal] [--json]``
  evaluates one fleet configuration (default: the start) and prints ``lambda2``, the cost, the
  adjacency ``A`` (N x N) and the per-requirement weights.
* ``gcm show SCENARIO [--positions ...] --out FIG.png`` draws the obstacles and the fleet in 3D,
  each link with its weight ``A_ij``, and ``lambda2`` in the title.
* ``gcm generate forest --seed S [--size X,Y,Z] [--density D] [--robots N] --out F.yaml``
  writes a procedural forest (:func:`gcm_env.generate.generate_forest`); ``gcm generate
  forest-hard --seed S [--robots N]`` the paper's Fig. 7 layout
  (:func:`gcm_env.forest_hard.generate_hard_forest`).

SCENARIO is a shipped name (``academic``) or a path to a YAML file. Bad input (unknown scenario,
malformed file, bad ``--positions``) prints one message naming the problem on stderr and exits
with code 2 (set ``GCM_DEBUG=1`` to get the traceback instead); outputs are written atomically
(temporary file, then rename).

Other packages extend the command: :func:`build_parser` returns the parser, whose subparsers
action is ``parser.subcommands``; each subcommand sets ``func`` (``args -> int`` exit code) with
``set_defaults``; ``main(argv, parser=...)`` parses, dispatches and maps errors to exit codes.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import textwrap
from collections.abc import Sequence
from typing import Any, NoReturn

import numpy as np

from gcm_env.argtypes import float_in, int_in
from gcm_env.atomic import check_writable
from gcm_env.jsonsafe import json_safe
from gcm_env.scenario import Scenario, ScenarioError, list_scenarios, load_scenario

EXIT_OK = 0
EXIT_BAD_INPUT = 2
# Above about 0.5 obstacles per m^2 a forest is full: more draws place nothing more.
MAX_DENSITY = 1.0
MAX_EXTENT = 1000.0  # m, per axis of a generated workspace
MAX_GENERATED = 5000  # obstacles a generated forest may ask for (density x area)


# ----------------------------------------------------------------------------- parsing helpers


class OneLineParser(argparse.ArgumentParser):
    """argparse, but a usage error is one line (``gcm plan: error: ...``) and exit code 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def non_empty_name(text: str) -> str:
    """An argparse ``type`` for ``--name``: what a scenario file accepts as its name."""
    from gcm_env.scenario import check_name

    why = check_name(text)
    if why is not None:
        raise argparse.ArgumentTypeError(why)
    return text


def parse_positions(text: str) -> np.ndarray:
    """Parse ``"x,y,z[,yaw];x,y,z[,yaw];..."`` (m, yaw in degrees) into q (N, 4), yaw in rad.

    Raises:
        ValueError: naming the robot and the value when a field is missing, not a number or
            not finite, or when fewer than 2 robots are given.
    """
    if not isinstance(text, str) or not text.strip():
        raise ValueError(
            "--positions is empty: expected 'x,y,z;x,y,z;...' (m, optional yaw in degrees)"
        )
    rows = [part.strip() for part in text.strip().strip(";").split(";")]
    out = []
    for i, row in enumerate(rows):
        fields = [f.strip() for f in row.split(",")]
        if len(fields) not in (3, 4):
            raise ValueError(
                f"--positions: robot {i} {row!r} has {len(fields)} numbers, expected x,y,z or "
                "x,y,z,yaw"
            )
        vals = []
        for j, f in enumerate(fields):
            label = "xyz"[j] if j < 3 else "yaw"
            try:
                v = float(f)
            except ValueError:
                raise ValueError(
                    f"--positions: robot {i} {label} = {f!r} is not a number"
                ) from None
            if not math.isfinite(v):
                raise ValueError(f"--positions: robot {i} {label} = {f!r} is not finite")
            vals.append(v)
        if len(vals) == 3:
            vals.append(0.0)
        vals[3] = math.radians(vals[3])
        out.append(vals)
    if len(out) < 2:
        raise ValueError(f"--positions: a fleet needs at least 2 robots, got {len(out)}")
    return np.array(out, dtype=float)


def parse_size(text: str) -> tuple[float, float, float]:
    """Parse ``"X,Y,Z"`` into three positive finite floats (m)."""
    parts = [p.strip() for p in str(text).split(",")]
    if len(parts) != 3:
        raise ValueError(f"--size {text!r}: expected three numbers X,Y,Z in metres")
    try:
        vals = tuple(float(p) for p in parts)
    except ValueError:
        raise ValueError(f"--size {text!r}: expected three numbers X,Y,Z in metres") from None
    if not all(math.isfinite(v) and 0 < v <= MAX_EXTENT for v in vals):
        raise ValueError(f"--size {text!r}: every extent must be a number in (0, {MAX_EXTENT:g}]")
    return vals  # type: ignore[return-value]


def configuration(
    scenario: Scenario, positions: str | None, config: str = "start"
) -> tuple[np.ndarray, str]:
    """The configuration to evaluate (N, 4) and a label: ``--positions`` or start/goal."""
    if positions is not None:
        q = parse_positions(positions)
        if q.shape[0] != scenario.n_robots:
            print(
                f"gcm: note: {q.shape[0]} robots given, scenario {scenario.name!r} has "
                f"{scenario.n_robots}",
                file=sys.stderr,
            )
        return q, "positions"
    if config not in ("start", "goal"):
        raise ValueError(f"--config must be start or goal, got {config!r}")
    return np.array(getattr(scenario, config)), config


def _matrix(a: np.ndarray, indent: str = "  ", fmt: str = "{:6.3f}") -> str:
    a = np.asarray(a)
    head = indent + "    " + "".join(f"{j:>7d}" for j in range(a.shape[1]))
    rows = [
        indent + f"{i:>3d} " + "".join(" " + fmt.format(v) for v in row) for i, row in enumerate(a)
    ]
    return "\n".join([head, *rows])


# ----------------------------------------------------------------------------- subcommands


def cmd_scenarios(args: argparse.Namespace) -> int:
    """``gcm scenarios``: one line per shipped scenario."""
    names = list_scenarios()
    if not names:
        print("no scenarios shipped", file=sys.stderr)
        return EXIT_OK
    width = max(len(n) for n in names)
    for name in names:
        try:
            s = load_scenario(name, check=False)
        except ScenarioError as e:
            print(f"{name:<{width}}  (cannot be loaded: {e})")
            continue
        ext = " x ".join(f"{v:g}" for v in (s.bounds.hi - s.bounds.lo))
        line = f"{name:<{width}}  {ext} m, {s.n_robots} robots, {len(s.obstacles)} obstacles"
        if args.verbose and s.description:
            pad = " " * (width + 2)
            line += "\n" + textwrap.fill(
                s.description, width=96, initial_indent=pad, subsequent_indent=pad
            )
        print(line)
    return EXIT_OK


def inspect_report(scenario: Scenario, q: np.ndarray, label: str = "start") -> dict[str, Any]:
    """Everything ``gcm inspect`` says about configuration ``q`` (N, 4), as plain Python."""
    from gcm_env.connectivity import GCMModel

    model = GCMModel.from_scenario(scenario)
    ev = model.evaluate(q, need_weights=True)
    w = ev.weights or {}
    return {
        "scenario": scenario.name,
        "source": scenario.source,
        "configuration": label,
        "n_robots": int(q.shape[0]),
        "n_obstacles": len(scenario.obstacles),
        "positions": np.column_stack([q[:, :3], np.degrees(q[:, 3])]),
        "lambda2": float(ev.lambda2),
        "cost": float(ev.cost),
        "valid": bool(ev.valid),
        "in_bounds": bool(ev.in_bounds),
        "reason": model.explain_invalid(q),
        "adjacency": ev.adjacency,
        "alpha": ev.alpha,
        "fiedler": ev.fiedler,
        "weights": dict(w),
    }


def _print_report(r: dict[str, Any]) -> None:
    n = r["n_robots"]
    print(
        f"scenario: {r['scenario']} ({n} robots, {r['n_obstacles']} obstacles), "
        f"configuration: {r['configuration']}"
    )
    print(f"valid: {'yes' if r['valid'] else 'no'}" + (f" ({r['reason']})" if r["reason"] else ""))
    print(f"lambda2: {r['lambda2']:.6g}")
    print(f"cost: {r['cost']:.6g}")
    print("adjacency A (N x N):")
    print(_matrix(r["adjacency"]))
    print(
        "alpha (per robot, hard requirements):  "
        + "  ".join(f"{i}: {a:.3f}" for i, a in enumerate(r["alpha"]))
    )
    w = r["weights"]
    names = {
        "gamma_a": "gamma_a (range, d_ij below D)",
        "gamma_b": "gamma_b (line of sight)",
        "beta": "beta (preferred distance d_0)",
        "alpha_r": "alpha_r (robot-robot keep-out cylinder)",
    }
    for key, title in names.items():
        if key in w:
            print(f"{title}:")
            print(_matrix(w[key]))
    if "alpha_e" in w:
        ae = np.asarray(w["alpha_e"])
        print("alpha_e (robot-obstacle clearance): obstacles with a weight below 1")
        for i in range(n):
            near = [(k, float(ae[i, k])) for k in np.flatnonzero(ae[i] < 1.0)]
            text = ", ".join(f"obstacle {k}: {v:.3f}" for k, v in near) if near else "none"
            print(f"  robot {i}: {text}")


def cmd_inspect(args: argparse.Namespace) -> int:
    """``gcm inspect``: evaluate one configuration, print text or JSON."""
    scenario = load_scenario(args.scenario)
    q, label = configuration(scenario, args.positions, args.config)
    report = inspect_report(scenario, q, label)
    if args.json:
        print(json.dumps(json_safe(report), allow_nan=False))
    else:
        _print_report(report)
    return EXIT_OK


def cmd_show(args: argparse.Namespace) -> int:
    """``gcm show``: a 3D picture of the scenario and one configuration with its links."""
    import matplotlib

    matplotlib.use("Agg")
    from gcm_env.connectivity import GCMModel
    from gcm_env.plotting import save_figure, scenario_figure

    check_writable(args.out, make_folders=True)  # before any drawing
    scenario = load_scenario(args.scenario)
    q, label = configuration(scenario, args.positions, args.config)
    model = GCMModel.from_scenario(scenario)
    ev = model.evaluate(q)
    state = "valid" if bool(ev.valid) else "INVALID"
    title = (
        f"{scenario.name} ({label}): $\\lambda_2$ = {float(ev.lambda2):.3f}, "
        f"cost = {float(ev.cost):.2f}, {state}"
    )
    fig = scenario_figure(
        scenario,
        q,
        ev.adjacency,
        title=title,
        show_goal=not args.no_goal,
        show_start=label != "start",
        elev=args.elev,
        azim=args.azim,
    )
    out = save_figure(fig, args.out, dpi=args.dpi)
    print(f"wrote {out} (lambda2 = {float(ev.lambda2):.4f}, cost = {float(ev.cost):.3f}, {state})")
    return EXIT_OK


def cmd_generate(args: argparse.Namespace) -> int:
    """``gcm generate forest``: write a procedural scenario file."""
    from gcm_env.generate import generate_forest
    from gcm_env.scenario import save_scenario

    if args.seed < 0:
        raise ValueError(f"--seed must be >= 0, got {args.seed}")
    check_writable(args.out, make_folders=True)  # before generating
    size = parse_size(args.size)
    asked = args.density * size[0] * size[1]
    if asked > MAX_GENERATED:
        raise ValueError(
            f"--density {args.density:g} on {size[0]:g} x {size[1]:g} m asks for {asked:.0f} "
            f"obstacles; at most {MAX_GENERATED}"
        )
    if args.kind == "forest-hard":  # the paper's Fig. 7 layout: its own size and densities
        from gcm_env.forest_hard import generate_hard_forest

        if args.size != "20,20,5" or args.density != 0.06:
            raise ValueError("gcm generate forest-hard: --size and --density do not apply")
        scenario = generate_hard_forest(args.seed, n_robots=args.robots, name=args.name)
    else:
        scenario = generate_forest(
            args.seed, size=size, density=args.density, n_robots=args.robots, name=args.name
        )
    save_scenario(scenario, args.out)
    print(
        f"wrote {args.out}: {scenario.name}, {len(scenario.obstacles)} obstacles, "
        f"{scenario.n_robots} robots"
    )
    return EXIT_OK


# ----------------------------------------------------------------------------- parser


def add_scenario_argument(p: argparse.ArgumentParser) -> None:
    """The positional SCENARIO argument shared by the subcommands."""
    p.add_argument(
        "scenario",
        metavar="SCENARIO",
        help="a shipped scenario name (see `gcm scenarios`) or a path to a YAML file",
    )


def add_configuration_arguments(p: argparse.ArgumentParser) -> None:
    """``--positions`` and ``--config``: which fleet configuration to use."""
    p.add_argument(
        "--positions",
        metavar='"x,y,z[,yaw];..."',
        help="fleet configuration: one x,y,z (m) per robot, optional yaw (degrees), "
        "robots separated by ';' (default: the scenario's start)",
    )
    p.add_argument(
        "--config",
        choices=("start", "goal"),
        default="start",
        help="use the scenario's start or goal when --positions is not given",
    )


def build_parser() -> argparse.ArgumentParser:
    """The ``gcm`` parser; ``parser.subcommands`` is its subparsers action (to add more)."""
    parser = OneLineParser(
        prog="gcm",
        description="Fleet planning under generalized connectivity (GCM): scenarios and tools.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    parser.subcommands = sub  # type: ignore[attr-defined]

    p = sub.add_parser("scenarios", help="list the shipped scenarios")
    p.add_argument("-v", "--verbose", action="store_true", help="also print the descriptions")
    p.set_defaults(func=cmd_scenarios)

    p = sub.add_parser("inspect", help="evaluate one fleet configuration of a scenario")
    add_scenario_argument(p)
    add_configuration_arguments(p)
    p.add_argument(
        "--json",
        action="store_true",
        help="print one JSON object (keys lambda2, cost, adjacency, valid, weights ...)",
    )
    p.set_defaults(func=cmd_inspect)

    p = sub.add_parser("show", help="draw a scenario and a fleet configuration in 3D")
    add_scenario_argument(p)
    add_configuration_arguments(p)
    p.add_argument(
        "--out",
        required=True,
        metavar="FIG.png",
        help="output picture (format from the suffix: png, pdf, svg)",
    )
    p.add_argument("--no-goal", action="store_true", help="do not mark the goal formation")
    p.add_argument(
        "--elev", type=float_in(-90, 90), default=35.0, help="view elevation, degrees [-90, 90]"
    )
    p.add_argument("--azim", type=float_in(-360, 360), default=-70.0, help="view azimuth, degrees")
    p.add_argument(
        "--dpi", type=int_in(10, 600), default=110, help="resolution of raster outputs [10, 600]"
    )
    p.set_defaults(func=cmd_show)

    p = sub.add_parser("generate", help="write a procedurally generated scenario")
    p.add_argument(
        "kind",
        choices=("forest", "forest-hard"),
        help="what to generate (forest-hard: the paper's Fig. 7 layout, gcm_env.forest_hard)",
    )
    p.add_argument("--seed", type=int_in(0, 2**63 - 1), required=True, help="random seed (>= 0)")
    p.add_argument(
        "--size",
        default="20,20,5",
        metavar="X,Y,Z",
        help="workspace extent in metres (default 20,20,5)",
    )
    p.add_argument(
        "--density",
        type=float_in(0, MAX_DENSITY),
        default=0.06,
        help=f"trees and rocks per square metre of ground, [0, {MAX_DENSITY:g}] (default 0.06)",
    )
    p.add_argument(
        "--robots", type=int_in(2, 100), default=4, help="fleet size, [2, 100] (default 4)"
    )
    p.add_argument(
        "--name",
        type=non_empty_name,
        default=None,
        help="scenario name, 1-100 printable characters (default forest-s<SEED>)",
    )
    p.add_argument("--out", required=True, metavar="F.yaml", help="output scenario file")
    p.set_defaults(func=cmd_generate)
    return parser


def main(
    argv: Sequence[str] | None = None, *, parser: argparse.ArgumentParser | None = None
) -> int:
    """Run ``gcm`` with ``argv`` (default ``sys.argv[1:]``); return the exit code.

    Args:
        argv: the arguments.
        parser: a parser from :func:`build_parser`, possibly extended with more subcommands.

    Returns:
        The subcommand's exit code; 2 for bad input (argparse errors, ``ScenarioError``,
        ``ValueError``, unreadable or unwritable files), with one message on stderr.
    """
    parser = build_parser() if parser is None else parser
    try:
        args = parser.parse_args(None if argv is None else list(argv))
    except SystemExit as e:  # argparse already printed usage and the error (or --help)
        return int(e.code) if isinstance(e.code, int) else EXIT_BAD_INPUT
    func = getattr(args, "func", None)
    if func is None:
        parser.print_help(sys.stderr)
        return EXIT_BAD_INPUT
    try:
        return int(func(args))
    except BrokenPipeError:  # `gcm inspect ... | head`: the reader left; not an error
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return EXIT_OK
    except (ScenarioError, ValueError) as e:
        if os.environ.get("GCM_DEBUG"):
            raise
        print(f"gcm {args.command}: error: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except OSError as e:
        if os.environ.get("GCM_DEBUG"):
            raise
        where = f" {e.filename}" if getattr(e, "filename", None) else ""
        print(f"gcm {args.command}: error:{where} {e.strerror or e}", file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":
    raise SystemExit(main())
