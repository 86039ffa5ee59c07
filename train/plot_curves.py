"""Learning curves: success rate against env steps, from the ``curve.json`` of training runs.

    python train/plot_curves.py --run PPO=models/ppo_academic --run BC+PPO=models/bc_ppo_academic \
        --level BC=0.85 --level expert=0.95 --out docs/img/learning_curves.png

``--run LABEL=FOLDER`` reads ``FOLDER/curve.json`` (points with ``env_steps`` and
``success_rate``, as ``train/ppo.py`` writes them: episodes from the scenario's start, validation
seeds); ``--tb LABEL=FOLDER`` plots SB3's ``rollout/success_rate`` from the TensorBoard logs
under ``FOLDER/tb`` (the training episodes, curriculum starts included); ``--dagger LABEL=DIR``
plots the clone's own success in each DAgger round of ``train/bc.py`` (``DIR/eval.json``)
against the env steps the clone has taken so far; ``--level LABEL=RATE``
draws a horizontal line (a policy that uses no env steps, such as BC or the expert). Written
atomically.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from gcm_env.atomic import atomic_output  # noqa: E402


def _pair(text: str) -> tuple[str, str]:
    label, sep, value = text.partition("=")
    if not sep or not label:
        raise argparse.ArgumentTypeError(f"expected LABEL=VALUE, got {text!r}")
    return label, value


def _tb_success(folder: Path) -> tuple[list[int], list[float]]:
    """SB3's ``rollout/success_rate`` (step, value) from every event file under ``folder``."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    points = []
    for f in sorted(folder.rglob("events.out.tfevents.*")):
        acc = EventAccumulator(str(f))
        acc.Reload()
        if "rollout/success_rate" in acc.Tags().get("scalars", []):
            points += [(e.step, e.value) for e in acc.Scalars("rollout/success_rate")]
    points.sort()
    return [p[0] for p in points], [p[1] for p in points]


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--run", type=_pair, action="append", default=[], metavar="LABEL=DIR")
    parser.add_argument("--tb", type=_pair, action="append", default=[], metavar="LABEL=DIR")
    parser.add_argument("--dagger", type=_pair, action="append", default=[], metavar="LABEL=DIR")
    parser.add_argument("--level", type=_pair, action="append", default=[], metavar="LABEL=RATE")
    parser.add_argument("--title", default="Academic-v1, validation seeds")
    parser.add_argument("--logx", action="store_true", help="env steps on a log scale")
    parser.add_argument("--out", required=True, metavar="PNG")
    args = parser.parse_args(argv)

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    for label, folder in args.run:
        path = Path(folder) / "curve.json"
        if not path.is_file():
            parser.error(f"--run {label}: no {path}")
        curve = json.loads(path.read_text())
        steps = [p["env_steps"] for p in curve]
        ax.plot(steps, [p["success_rate"] for p in curve], marker="o", ms=3, label=label)
    for label, folder in args.tb:
        steps, values = _tb_success(Path(folder) / "tb")
        if not steps:
            parser.error(f"--tb {label}: no rollout/success_rate under {folder}/tb")
        ax.plot(steps, values, lw=1, alpha=0.8, label=label)
    for label, folder in args.dagger:
        path = Path(folder) / "eval.json"
        rounds = json.loads(path.read_text())["summary"].get("dagger") if path.is_file() else None
        if not rounds:
            parser.error(f"--dagger {label}: no DAgger rounds in {path}")
        steps = [sum(r["clone_steps"] for r in rounds[: k + 1]) for k in range(len(rounds))]
        ax.plot(steps, [r["clone_success"] for r in rounds], marker="s", ms=3, label=label)
    drawn = len(args.run) + len(args.tb) + len(args.dagger)
    for k, (label, rate) in enumerate(args.level):
        ax.axhline(float(rate), ls="--", color=f"C{k + drawn}", label=label)
    ax.set_xlabel("env steps")
    if args.logx:
        ax.set_xscale("log")
    ax.set_ylabel("success rate")
    ax.set_ylim(-0.02, 1.02)
    ax.set_title(args.title)
    ax.grid(alpha=0.3)
    ax.legend(loc="center right", fontsize=8)
    fig.tight_layout()
    with atomic_output(args.out) as tmp:
        fig.savefig(tmp, dpi=110)


if __name__ == "__main__":
    main()
