"""``gcm bench-report``: Markdown tables and PNG plots from a results database.

Tables, per scenario and planner: runs, success with its 95 % Wilson interval, time to first
solution and average cost (solved runs; mean with a 95 % Student-t interval, and the median),
path length, smoothing gain (post-processed specs), the two acceptance measures (accepted
extensions over attempts; valid samples over samples, ``+samples`` specs), the other outcomes
(no path, invalid path, timeout, crash); then, when a peer planner is named, the ratio of each
planner's median time to the peer's per scenario, with the scenario's fleet size and obstacle
density. Plots: time and cost distributions (one panel per scenario), success against budget
(the fraction of runs solved within ``t`` s, for ``t`` up to the time limit: a run that found
its path after ``t`` s would have failed under a budget of ``t``) and cost against time.
"""

from __future__ import annotations

import math
import statistics
from collections import defaultdict
from pathlib import Path

from gcm_env.stats import wilson_interval

__all__ = ["mean_ci", "report", "tables", "wilson"]

# two-sided 95 % Student-t quantiles by degrees of freedom (no scipy dependency)
_T95 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306,
        9: 2.262, 10: 2.228, 12: 2.179, 15: 2.131, 20: 2.086, 30: 2.042, 60: 2.000}  # fmt: skip


def _t95(df: int) -> float:
    keys = [k for k in _T95 if k <= df]
    return _T95[max(keys)] if keys else _T95[1]  # conservative between table entries


#: 95 % Wilson score interval of a proportion ``k / n`` (``(0, 1)`` when ``n == 0``); the one
#: ``gcm evaluate`` reports too.
wilson = wilson_interval


def mean_ci(xs: list[float]) -> tuple[float | None, float | None]:
    """Mean and the half-width of its 95 % Student-t interval (None when undefined)."""
    xs = [x for x in xs if x is not None]
    if not xs:
        return None, None
    if len(xs) == 1:
        return xs[0], None
    return statistics.fmean(xs), _t95(len(xs) - 1) * statistics.stdev(xs) / math.sqrt(len(xs))


def _f(x: float | None, nd: int = 2) -> str:
    return "-" if x is None else f"{x:.{nd}f}"


def _pm(xs: list[float], nd: int = 2) -> str:
    m, h = mean_ci(xs)
    if m is None:
        return "-"
    return f"{m:.{nd}f}" if h is None else f"{m:.{nd}f} ± {h:.{nd}f}"


def _median(xs):
    xs = [x for x in xs if x is not None]
    return statistics.median(xs) if xs else None


def _groups(runs: list[dict]) -> dict[tuple[str, str], list[dict]]:
    g: dict[tuple[str, str], list[dict]] = defaultdict(list)
    for r in runs:
        g[(r["experiment"], r["planner"])].append(r)
    return g


def tables(runs: list[dict], *, peer: str | None = None) -> str:
    """The Markdown tables of ``runs`` (:meth:`BenchDB.runs`)."""
    if not runs:
        return "No runs in the database.\n"
    g = _groups(runs)
    lines = [
        "| scenario | planner | runs | success (95 % CI) | time to first solution, s "
        "(mean ± 95 % CI) | median | average cost (mean ± CI) | path length, m | smoothing "
        "gain | accepted extensions | valid samples | no path / invalid / timeout / crash |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for (_, planner), rs in g.items():
        ok = [r for r in rs if r["solved"]]
        lo, hi = wilson(len(ok), len(rs))
        counts = [sum(r["status"] == s for r in rs) for s in ("no path", "invalid path",
                                                               "timeout", "crash")]  # fmt: skip
        gains = [r["smoothing gain"] for r in ok if r["smoothing gain"] is not None]
        acc = [r["acceptance rate"] for r in rs if r["acceptance rate"] is not None]
        vs = [r["valid sample rate"] for r in rs if r["valid sample rate"] is not None]
        lines.append(
            f"| {rs[0]['experiment'].split('/', 1)[-1]} | {planner} | {len(rs)} | "
            f"{len(ok)}/{len(rs)} ({100 * lo:.0f}-{100 * hi:.0f} %) | "
            f"{_pm([r['time to first solution'] for r in ok])} | "
            f"{_f(_median([r['time to first solution'] for r in ok]))} | "
            f"{_pm([r['solution cost'] for r in ok])} | "
            f"{_f(_median([r['solution length'] for r in ok]), 1)} | "
            f"{_pm([100 * x for x in gains], 1) + ' %' if gains else '-'} | "
            f"{_f(100 * statistics.fmean(acc), 1) + ' %' if acc else '-'} | "
            f"{_f(100 * statistics.fmean(vs), 1) + ' %' if vs else '-'} | "
            f"{' / '.join(map(str, counts))} |"
        )
    out = "\n".join(lines) + "\n"
    if peer is not None:
        out += "\n" + _ratio_table(runs, peer)
    return out


def _ratio_table(runs: list[dict], peer: str) -> str:
    """Median time of each planner over the peer's, per scenario (solved runs only)."""
    by_exp: dict[str, dict[str, list[dict]]] = defaultdict(lambda: defaultdict(list))
    meta: dict[str, dict] = {}
    for r in runs:
        by_exp[r["experiment"]][r["planner"]].append(r)
        meta[r["experiment"]] = r
    planners = [p for p in dict.fromkeys(r["planner"] for r in runs) if p != peer]
    head = "| scenario | robots | obstacles / m^2 | " + " | ".join(
        f"{p} / {peer}" for p in planners
    )
    lines = [
        f"Time to first solution: median over solved runs, as a ratio to {peer} "
        "(below 1: faster than the peer; `-`: one side solved nothing).\n",
        head + " |",
        "|---|---|---|" + "---|" * len(planners),
    ]
    for exp, per in by_exp.items():
        t_peer = _median([r["time to first solution"] for r in per.get(peer, []) if r["solved"]])
        cells = []
        for p in planners:
            t = _median([r["time to first solution"] for r in per.get(p, []) if r["solved"]])
            cells.append(_f(t / t_peer, 3) if t is not None and t_peer else "-")
        m = meta[exp]
        lines.append(
            f"| {exp.split('/', 1)[-1]} | {m['robots']} | {m['density']:.3f} | "
            + " | ".join(cells)
            + " |"
        )
    return "\n".join(lines) + "\n"


def plots(runs: list[dict], out_dir: str | Path) -> list[Path]:
    """Write ``time.png``, ``cost.png``, ``success.png``, ``cost_time.png``; returns the paths."""
    from matplotlib.figure import Figure

    from gcm_env.plotting import save_figure

    out_dir = Path(out_dir)
    exps = list(dict.fromkeys(r["experiment"] for r in runs))
    planners = list(dict.fromkeys(r["planner"] for r in runs))
    colours = {p: f"C{i % 10}" for i, p in enumerate(planners)}
    ncol = min(4, len(exps))
    nrow = math.ceil(len(exps) / ncol)
    written = []

    def grid(title: str):
        fig = Figure(figsize=(4.2 * ncol, 3.4 * nrow), dpi=100)
        axes = fig.subplots(nrow, ncol, squeeze=False).ravel()
        for ax in axes[len(exps) :]:
            ax.set_visible(False)
        fig.suptitle(title)
        return fig, axes

    def per(exp: str, planner: str) -> list[dict]:
        return [r for r in runs if r["experiment"] == exp and r["planner"] == planner]

    for key, fname, label in (
        ("time to first solution", "time.png", "time to first solution (s), solved runs"),
        ("solution cost", "cost.png", "average path cost, solved runs"),
    ):
        fig, axes = grid(label)
        for ax, exp in zip(axes, exps, strict=False):
            data = [[r[key] for r in per(exp, p) if r["solved"]] for p in planners]
            pos = [i for i, d in enumerate(data) if d]
            if pos:
                ax.boxplot([data[i] for i in pos], positions=pos, widths=0.6)
                for i in pos:
                    ax.plot([i] * len(data[i]), data[i], "o", ms=3, color=colours[planners[i]])
            ax.set_xticks(range(len(planners)), planners, rotation=35, ha="right", fontsize=7)
            ax.set_xlim(-0.7, len(planners) - 0.3)
            ax.set_title(exp.split("/", 1)[-1], fontsize=9)
            if key.startswith("time"):
                ax.set_yscale("log")
        fig.tight_layout()
        written.append(Path(save_figure(fig, out_dir / fname)))

    fig, axes = grid("success against budget: fraction of runs solved within t")
    for ax, exp in zip(axes, exps, strict=False):
        for p in planners:
            rs = per(exp, p)
            if not rs:
                continue
            limit = rs[0]["timelimit"]
            ts = sorted(r["time to first solution"] for r in rs if r["solved"])
            xs = [0.0, *ts, limit]
            ys = [0.0, *[(i + 1) / len(rs) for i in range(len(ts))], len(ts) / len(rs)]
            ax.step(xs, ys, where="post", color=colours[p], label=p)
        ax.set_ylim(-0.03, 1.03)
        ax.set_xlabel("budget t (s)", fontsize=8)
        ax.set_title(exp.split("/", 1)[-1], fontsize=9)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    written.append(Path(save_figure(fig, out_dir / "success.png")))

    fig, axes = grid("average path cost against time to first solution")
    for ax, exp in zip(axes, exps, strict=False):
        for p in planners:
            ok = [r for r in per(exp, p) if r["solved"]]
            if ok:
                ax.plot(
                    [r["time to first solution"] for r in ok],
                    [r["solution cost"] for r in ok],
                    "o",
                    ms=4,
                    color=colours[p],
                    label=p,
                )
        ax.set_xscale("log")
        ax.set_xlabel("time (s)", fontsize=8)
        ax.set_title(exp.split("/", 1)[-1], fontsize=9)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    written.append(Path(save_figure(fig, out_dir / "cost_time.png")))
    return written


def report(
    db_path: str | Path,
    *,
    out: str | Path | None = None,
    plot_dir: str | Path | None = None,
    peer: str | None = None,
    experiment: str | None = None,
) -> str:
    """Tables of ``db_path`` as Markdown (written to ``out`` too), plots into ``plot_dir``."""
    import sqlite3

    from baselines.bench.db import BenchDB

    path = Path(db_path)
    with BenchDB(path, readonly=True) as db:  # a report never writes to the database
        try:
            runs = db.runs(experiment)
        except sqlite3.DatabaseError as exc:  # a damaged page met while reading
            raise ValueError(f"{path}: damaged database ({exc})") from exc
    if peer is not None and peer not in {r["planner"] for r in runs}:
        raise ValueError(f"--peer {peer!r}: no runs of that planner in {path}")
    text = tables(runs, peer=peer)
    if out is not None:
        from gcm_env.atomic import atomic_write_text

        atomic_write_text(out, text)
    if plot_dir is not None and runs:
        plots(runs, plot_dir)
    return text
