"""``gcm evaluate``: one policy, one env id, one episode per seed (:mod:`baselines.data.evaluate`).

* ``gcm evaluate POLICY --env ENV_ID [--env-kwarg KEY=VALUE ...] --seeds A-B [--json OUT]
  [--video OUT.mp4] [--shield] [--shield-mode hold|brake] [--shield-choice goal|command]
  [--dither SIGMA [--dither-growth G] [--dither-hold H] [--dither-withdraw]] [-q]``. POLICY is
  ``expert``, a controller (``go-to-goal``, ``gradient``, ``potential-field``, ``predictive-field``,
  ``predictive-detour``) or a policy saved by ``train/`` (``models/NAME`` or its
  ``policy.pt``). ``--seeds`` takes ``A-B`` (inclusive), a comma list, or both
  (``1,5,10-19``). ``--env-kwarg`` values are read as YAML (``start_noise=0.1``,
  ``scenario=my.yaml``, ``task_config={terminate_on_low_lambda2: true}``).
* Prints the summary; ``--json`` writes ``{"episodes": [...], "summary": {...}, ...}``
  atomically; ``--video`` renders the first seed's episode (needs moviepy, the ``dev`` extra).
  ``--shield`` wraps POLICY in the safety filter (:mod:`baselines.policies.shield`): each row
  gains ``shield_interventions``, the summary ``shield_rate`` (replaced steps / all steps);
  ``--shield-mode brake`` (implies ``--shield``) checks the action for one step and then
  braking to a stop instead of the action held for 8 steps; ``--shield-choice command``
  (implies ``--shield``) replaces an unsafe action by the safe alternative nearest to it
  instead of the one whose fleet ends nearest the goal. ``--dither SIGMA`` adds random
  pushes of that standard deviation to the robots that have stalled
  (:mod:`baselines.policies.dither`; the shield, if any, checks the pushed command): rows gain
  ``dither_steps``, the summary ``dither_rate``; ``--dither-growth G`` lets a robot's push grow
  with its run of stalled steps, up to G times SIGMA; ``--dither-hold H`` keeps each draw of a
  robot's push for H steps; ``--dither-withdraw`` (behind the shield) lets a pushed action the
  shield refuses give way to the policy's own where that is safe (rows: ``shield_fallbacks``,
  summary: ``fallback_rate``, apart from the shield's replacements).
  Exit 0 on success, 2 on bad input.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

import yaml

from baselines.cli.seeds import parse_seeds
from gcm_env.atomic import atomic_output, atomic_write_text, check_writable
from gcm_env.jsonsafe import json_safe

__all__ = ["add_evaluate_command", "cmd_evaluate", "parse_env_kwarg", "parse_seeds"]


def parse_env_kwarg(text: str) -> tuple[str, Any]:
    """``KEY=VALUE`` with the value read as YAML (numbers, booleans, mappings, strings)."""
    key, sep, value = text.partition("=")
    if not sep or not key.strip():
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {text!r}")
    try:
        return key.strip(), yaml.safe_load(value)
    except yaml.YAMLError:
        raise argparse.ArgumentTypeError(f"{key}: cannot read value {value!r}") from None


def add_expert_option(p: argparse.ArgumentParser, prefix: str = "") -> None:
    """``--expert KEY=VALUE`` (repeatable): an ``ExpertConfig`` setting, value read as YAML."""
    p.add_argument(
        "--expert",
        type=parse_env_kwarg,
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help=f"{prefix}an ExpertConfig setting (repeatable), e.g. reference=shared clock=progress",
    )


def add_evaluate_command(sub: Any) -> None:
    """Add ``evaluate`` to the subparsers action of the ``gcm`` parser."""
    p = sub.add_parser("evaluate", help="run a policy on fixed seeds; success, lambda2, compute")
    p.add_argument(
        "policy",
        metavar="POLICY",
        help="expert, go-to-goal, gradient, potential-field, predictive-field, predictive-detour, "
        "predictive-escape, "
        "or a policy saved by train/ (folder or policy.pt)",
    )
    p.add_argument("--env", required=True, metavar="ENV_ID", help="registered id, gcm_env/...")
    p.add_argument(
        "--env-kwarg",
        type=parse_env_kwarg,
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="argument of gymnasium.make (repeatable; value read as YAML)",
    )
    p.add_argument("--seeds", type=parse_seeds, required=True, metavar="A-B", help="episode seeds")
    add_expert_option(p, "POLICY expert: ")
    p.add_argument("--json", default=None, metavar="OUT", help="write rows and summary here")
    p.add_argument("--video", default=None, metavar="OUT.mp4", help="render the first episode")
    p.add_argument(
        "--shield",
        action="store_true",
        help="wrap POLICY in the safety filter; reports how often it replaced the action",
    )
    p.add_argument(
        "--shield-mode",
        choices=("hold", "brake"),
        default=None,
        help="the shield's check (implies --shield): hold (the action held for 8 steps, the "
        "default) or brake (the action for one step, then braking to a stop)",
    )
    p.add_argument(
        "--shield-choice",
        choices=("goal", "command"),
        default=None,
        help="the shield's replacement for an unsafe action (implies --shield): the safe "
        "alternative whose fleet ends nearest the goal (goal, the default) or the one nearest "
        "the action itself (command, the minimally invasive choice)",
    )
    p.add_argument(
        "--dither",
        type=_positive_float,
        default=None,
        metavar="SIGMA",
        help="push each robot that has stalled (its goal distance down by less than 0.3 m in "
        "100 steps) by Gaussian noise of this standard deviation (e.g. 0.2); reports how often",
    )
    p.add_argument(
        "--dither-growth",
        type=_positive_float,
        default=None,
        metavar="G",
        help="with --dither: the push grows with a robot's run of stalled steps, by SIGMA every "
        "100 steps, up to G times SIGMA (G >= 1; default 1, a constant push)",
    )
    p.add_argument(
        "--dither-hold",
        type=_positive_int,
        default=None,
        metavar="H",
        help="with --dither: a robot keeps each draw of its push for H steps (default 1, a new "
        "draw every step)",
    )
    p.add_argument(
        "--dither-withdraw",
        action="store_true",
        help="with --dither behind the shield: a pushed action the shield refuses gives way to "
        "the policy's own where that is safe, before the shield's filter (counted apart)",
    )
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_evaluate)


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}")
    return value


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a finite number > 0, got {text!r}")
    return value


def _progress(total: int, quiet: bool):
    """A tqdm bar on a terminal, else nothing (returns an update callable)."""
    if quiet or not sys.stderr.isatty():
        return lambda row: None, lambda: None
    from tqdm import tqdm

    bar = tqdm(total=total, desc="evaluate", unit="ep", file=sys.stderr)

    def update(row: dict) -> None:
        bar.update(1)
        bar.set_postfix(success=row["success"], cause=row["cause"] or "time")

    return update, bar.close


def record_video(
    policy_spec: Any,
    env_id: str,
    env_kwargs: dict,
    seed: int,
    out: str,
    shield: Any = False,
    dither: float | dict | None = None,
) -> None:
    """Render one episode of the policy (shielded if ``shield``, pushed if ``dither``, as
    ``evaluate``'s) to ``out`` (mp4 through moviepy), atomically."""
    import gymnasium as gym

    from baselines.data.evaluate import make_policy, wrapped

    try:
        from moviepy import ImageSequenceClip
    except ImportError:
        raise ValueError("--video needs moviepy (pip install moviepy, in the dev extra)") from None
    env = gym.make(env_id, render_mode="rgb_array", **env_kwargs)
    policy = wrapped(make_policy(policy_spec), shield, dither)
    obs, _ = env.reset(seed=seed)
    policy.reset(env, seed)
    frames, done = [env.render()], False
    while not done:
        obs, _, terminated, truncated, _ = env.step(policy.act(obs))
        frames.append(env.render())
        done = terminated or truncated
    fps = env.metadata.get("render_fps", 10)
    env.close()
    with atomic_output(out) as tmp:
        ImageSequenceClip(frames, fps=fps).write_videofile(str(tmp), logger=None)


def cmd_evaluate(args: argparse.Namespace) -> int:
    from baselines.data.evaluate import evaluate

    for path in (args.json, args.video):
        if path is not None:
            check_writable(path, make_folders=True)
    env_kwargs = dict(args.env_kwarg)
    policy: Any = args.policy
    if args.expert:
        if args.policy != "expert":
            raise ValueError(f"--expert sets the planner expert's settings, not {args.policy!r}'s")
        from baselines.policies.expert import ExpertConfig, ExpertPolicy

        policy = ExpertPolicy(ExpertConfig().with_overrides(dict(args.expert)))
        policy.name = "expert " + " ".join(f"{k}={v}" for k, v in args.expert)
    shield: Any = args.shield_mode or args.shield
    if args.shield_choice is not None:
        shield = {"mode": args.shield_mode or "hold", "choice": args.shield_choice}
    dither: Any = args.dither
    settings = {
        "growth": args.dither_growth,
        "hold": args.dither_hold,
        "withdraw": args.dither_withdraw or None,
    }
    settings = {k: v for k, v in settings.items() if v is not None}
    if settings:
        if args.dither is None:
            names = ", ".join(f"--dither-{k}" for k in settings)
            raise ValueError(f"{names} needs --dither SIGMA")
        if "withdraw" in settings and not shield:
            raise ValueError("--dither-withdraw needs --shield or --shield-mode")
        dither = {"sigma": args.dither, **settings}
    update, close = _progress(len(args.seeds), args.quiet)
    try:
        result = evaluate(
            policy,
            args.env,
            args.seeds,
            env_kwargs,
            on_episode=update,
            shield=shield,
            dither=dither,
        )
    finally:
        close()
    s = result["summary"]
    lo, hi = s["success_ci95"]
    print(
        f"{result['policy']} on {args.env}: success {s['success_rate']:.0%} "
        f"(95% CI {lo:.0%}-{hi:.0%}), violations {s['violation_rate']:.0%} "
        f"{s['violations_by_cause']}, lambda2 mean {s['mean_lambda2']:.3f} "
        f"min {s['min_lambda2']:.3f}, steps {s['mean_steps']:.0f}, "
        f"return {s['mean_return']:.1f}, compute {s['compute_s_per_episode']:.4f} s/episode"
        + (f", shield replaced {s['shield_rate']:.1%} of steps" if "shield_rate" in s else "")
        + (f", pushes withdrawn in {s['fallback_rate']:.1%}" if s.get("fallback_rate") else "")
        + (f", pushes in {s['dither_rate']:.1%} of steps" if "dither_rate" in s else "")
    )
    if args.json is not None:
        atomic_write_text(args.json, json.dumps(json_safe(result), indent=1) + "\n")
    if args.video is not None:
        record_video(policy, args.env, env_kwargs, args.seeds[0], args.video, shield, dither)
    return 0
