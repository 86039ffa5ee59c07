"""What the training scripts share: flags from a dataclass, several seeds at once, outputs.

* :func:`parse_args`: one ``--flag`` per field of the script's ``Args`` dataclass (its
  docstring-per-field is the help), plus ``--seeds S [S ...]`` (one run per seed),
  ``--workers K`` and ``--ray [ADDRESS]``.
* :func:`run_seeds`: one run of ``train_one(args)`` per seed, each in ``OUT/seed_S`` when
  there are several, in parallel local processes or on Ray (``baselines.data.parallel.run_tasks``,
  the project's one parallel backend).
* :func:`write_json`, :func:`command_line`: outputs written atomically, the command recorded.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import shlex
import sys
import typing
from collections.abc import Callable
from pathlib import Path
from typing import Any

from baselines.data.evaluate import TRAIN_SEED_LIMIT, check_training_seeds
from gcm_env.atomic import atomic_write_text
from gcm_env.jsonsafe import json_safe

__all__ = ["command_line", "field_docs", "parse_args", "run_seeds", "write_json"]


def field_docs(cls: type) -> dict[str, str]:
    """The docstring under each field of a dataclass (CleanRL's help text), by field name."""
    import ast
    import inspect

    docs: dict[str, str] = {}
    for klass in reversed([k for k in cls.__mro__ if dataclasses.is_dataclass(k)]):
        tree = ast.parse(inspect.getsource(klass))
        body = tree.body[0].body  # type: ignore[attr-defined]
        for a, b in zip(body[:-1], body[1:], strict=True):
            if isinstance(a, ast.AnnAssign) and isinstance(b, ast.Expr):
                if isinstance(b.value, ast.Constant) and isinstance(b.value.value, str):
                    docs[a.target.id] = b.value.value  # type: ignore[union-attr]
    return docs


def _bool(text: str) -> bool:
    if text.lower() in ("1", "true", "yes", "on"):
        return True
    if text.lower() in ("0", "false", "no", "off"):
        return False
    raise argparse.ArgumentTypeError(f"expected true or false, got {text!r}")


def parse_args(cls: type, description: str, argv: list[str] | None = None) -> tuple[Any, dict]:
    """``(Args, runner)``: the script's arguments and ``{"seeds", "workers", "ray"}``."""
    parser = argparse.ArgumentParser(description=description)
    docs = field_docs(cls)
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        flag = "--" + f.name.replace("_", "-")
        hint, default = hints[f.name], f.default
        helptext = f"{docs.get(f.name, '')} (default {default})"
        if typing.get_origin(hint) is tuple:
            parser.add_argument(flag, type=int, nargs="+", default=list(default), help=helptext)
        elif hint is bool:
            parser.add_argument(flag, type=_bool, default=default, help=helptext)
        else:
            parser.add_argument(flag, type=hint, default=default, help=helptext)
    parser.add_argument(
        "--seeds", type=int, nargs="+", default=None, help="several runs, one per seed"
    )
    parser.add_argument("--workers", type=int, default=None, help="seeds trained at once")
    parser.add_argument(
        "--ray",
        nargs="?",
        const="",
        default=None,
        metavar="ADDRESS",
        help="run the seeds on Ray (no ADDRESS: a local Ray; else ray.init(address=ADDRESS))",
    )
    ns = vars(parser.parse_args(argv))
    runner = {k: ns.pop(k) for k in ("seeds", "workers", "ray")}
    for f in dataclasses.fields(cls):
        if typing.get_origin(hints[f.name]) is tuple:
            ns[f.name] = tuple(ns[f.name])
    args = cls(**ns)
    seeds = runner["seeds"] or [args.seed]
    check_training_seeds(seeds, "--seeds")
    runner["seeds"] = seeds
    return args, runner


def run_seeds(train_one: Callable[[Any], dict], args: Any, runner: dict) -> list[dict]:
    """Train one run per seed; several seeds go to ``OUT/seed_S`` and run in parallel."""
    seeds = runner["seeds"]
    if len(seeds) == 1 and runner["ray"] is None:
        return [train_one(dataclasses.replace(args, seed=seeds[0]))]
    from baselines.data.parallel import run_tasks

    tasks = [
        dataclasses.replace(args, seed=s, out=str(Path(args.out) / f"seed_{s}")) for s in seeds
    ]
    results: list[dict] = [{} for _ in seeds]
    for i, result in run_tasks(train_one, tasks, workers=runner["workers"], ray=runner["ray"]):
        if not isinstance(result, dict):
            print(f"seed {seeds[i]}: {result}", file=sys.stderr)
            result = {"seed": seeds[i], "error": str(result)}
        results[i] = result
    write_json(Path(args.out) / "seeds.json", {"seeds": seeds, "runs": results})
    return results


def json_object(text: str, option: str) -> dict[str, Any]:
    """The JSON object of a command-line option (``""``: none); one clear error otherwise."""
    if not text:
        return {}
    try:
        value = json.loads(text)
    except json.JSONDecodeError as e:
        raise ValueError(f"{option}: not JSON ({e}): {text!r}") from None
    if not isinstance(value, dict):
        raise ValueError(f"{option}: must be a JSON object, got {text!r}")
    return value


def write_json(path: str | Path, obj: Any) -> None:
    """``obj`` as indented JSON at ``path`` (folders made), atomically."""
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, json.dumps(json_safe(obj), indent=1) + "\n")


def command_line() -> str:
    """The command that runs this process, to record beside its outputs."""
    return " ".join(shlex.quote(a) for a in [Path(sys.executable).name, *sys.argv])


def training_seed(seed: int, k: int) -> int:
    """The k-th env seed of a run: distinct per run, always below ``TRAIN_SEED_LIMIT``."""
    s = (seed * 10_007 + k) % TRAIN_SEED_LIMIT
    return s
