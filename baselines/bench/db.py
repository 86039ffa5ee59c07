"""The results database: SQLite, laid out like OMPL's benchmark database.

OMPL's ``ompl_benchmark_statistics.py`` writes ``experiments``, ``plannerConfigs``, ``enums``,
``runs`` and ``progress`` tables, read by Planner Arena and other tools; this module keeps the
same tables, key columns and names (run properties as columns whose names may hold spaces, the
``status`` column an enum described in ``enums``) and adds what a GCM sweep needs. The schema
is documented in ``docs/results.md`` ("Planner evaluation").

* ``experiments``: one row per (sweep name, scenario): OMPL's columns (``name``, ``totaltime``,
  ``timelimit``, ``memorylimit``, ``runcount``, ``version``, ``hostname``, ``cpuinfo``,
  ``date``, ``seed``, ``setup``) plus ``scenario``, ``robots``, ``obstacles``, ``density``
  (obstacles per square metre of ground), ``planar``, ``maxiterations``.
* ``plannerConfigs``: one row per planner spec (``name``; ``settings`` as JSON).
* ``runs``: one row per (experiment, planner, seed), unique, so a sweep resumes by skipping the
  rows it finds. See :data:`RUN_COLUMNS`.
* ``progress``: ``(runid, time)`` rows sampled during a run (``iterations``, ``graph states``).

The database is written by the sweep's parent process only, one transaction per finished run:
an interrupted sweep loses at most the runs in flight.
"""

from __future__ import annotations

import json
import socket
import sqlite3
from collections.abc import Iterable
from datetime import datetime, timezone
from pathlib import Path

__all__ = ["RUN_COLUMNS", "STATUS", "BenchDB"]

# value -> (name, description); OMPL's PlannerStatus values where one fits, then ours
STATUS = {
    0: ("unknown", "unknown"),
    4: ("timeout", "killed from outside after its budget (plus the grace period)"),
    6: ("solved", "exact solution, re-checked valid by the harness"),
    7: ("crash", "the planner raised or its process died; see message"),
    10: ("no path", "returned within its budget without a path"),
    11: ("invalid path", "returned a path that the harness's checker rejects"),
}
STATUS_VALUE = {name: value for value, (name, _) in STATUS.items()}

# column -> SQL type; the record keys of baselines.bench.runner.run_one
RUN_COLUMNS = {
    "seed": "INTEGER",
    "status": "ENUM",
    "solved": "BOOLEAN",  # a valid path (OMPL: an exact solution)
    "valid": "BOOLEAN",  # the returned path passed the check (NULL: no path returned)
    "time": "REAL",  # s of planning (set-up excluded)
    "time to first solution": "REAL",
    "iterations": "INTEGER",
    "graph states": "INTEGER",
    "solution cost": "REAL",  # arc-length average GCM cost of the raw path
    "solution length": "REAL",  # m, FleetSpace.path_length
    "solution waypoints": "INTEGER",
    "simplification time": "REAL",  # s of NEB + shortcut
    "simplified solution cost": "REAL",
    "simplified solution length": "REAL",
    "smoothing gain": "REAL",  # 1 - simplified cost / raw cost
    "accepted extensions": "INTEGER",
    "extension attempts": "INTEGER",
    "acceptance rate": "REAL",  # accepted extensions / attempts
    "samples": "INTEGER",
    "valid samples": "INTEGER",
    "valid sample rate": "REAL",  # valid samples / samples (+samples specs only)
    "wall time": "REAL",  # s the run's process lived, set-up included
    "message": "TEXT",
    "stats": "TEXT",  # the planner's statistics, JSON
}


def _q(name: str) -> str:
    return '"' + name.replace('"', '""') + '"'


class BenchDB:
    """An open results database (created with the schema when new).

    Args:
        path: the SQLite file.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        if self.path.exists() and not self.path.is_file():
            raise ValueError(f"{self.path}: not a regular file")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        try:
            self.conn = sqlite3.connect(str(self.path))
            self.conn.execute("PRAGMA foreign_keys = ON")
            self._create()
        except sqlite3.DatabaseError as exc:
            raise ValueError(f"{self.path}: not a benchmark database ({exc})") from exc

    def close(self) -> None:
        self.conn.close()

    def __enter__(self) -> BenchDB:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _create(self) -> None:
        cols = ", ".join(f"{_q(k)} {v}" for k, v in RUN_COLUMNS.items())
        with self.conn:
            self.conn.executescript(
                f"""
                CREATE TABLE IF NOT EXISTS experiments (
                    id INTEGER PRIMARY KEY AUTOINCREMENT, name VARCHAR(512) UNIQUE,
                    totaltime REAL, timelimit REAL, memorylimit REAL, runcount INTEGER,
                    version VARCHAR(128), hostname VARCHAR(1024), cpuinfo TEXT, date DATETIME,
                    seed INTEGER, setup TEXT, scenario TEXT, robots INTEGER, obstacles INTEGER,
                    density REAL, planar BOOLEAN, maxiterations INTEGER);
                CREATE TABLE IF NOT EXISTS plannerConfigs (
                    id INTEGER PRIMARY KEY AUTOINCREMENT, name VARCHAR(512) NOT NULL UNIQUE,
                    settings TEXT);
                CREATE TABLE IF NOT EXISTS enums (
                    name VARCHAR(512), value INTEGER, description TEXT,
                    PRIMARY KEY (name, value));
                CREATE TABLE IF NOT EXISTS runs (
                    id INTEGER PRIMARY KEY AUTOINCREMENT, experimentid INTEGER,
                    plannerid INTEGER, {cols},
                    FOREIGN KEY (experimentid) REFERENCES experiments(id) ON DELETE CASCADE,
                    FOREIGN KEY (plannerid) REFERENCES plannerConfigs(id) ON DELETE CASCADE,
                    UNIQUE (experimentid, plannerid, seed));
                CREATE TABLE IF NOT EXISTS progress (
                    runid INTEGER, time REAL, iterations INTEGER, "graph states" INTEGER,
                    PRIMARY KEY (runid, time),
                    FOREIGN KEY (runid) REFERENCES runs(id) ON DELETE CASCADE);
                """
            )
            self.conn.executemany(
                "INSERT OR IGNORE INTO enums VALUES ('status', ?, ?)",
                [(v, f"{n}: {d}") for v, (n, d) in STATUS.items()],
            )

    # ------------------------------------------------------------------ writing

    def experiment(
        self,
        name: str,
        *,
        scenario: str,
        info: dict,
        timelimit: float,
        maxiterations: int | None,
        runcount: int,
        version: str,
        cpuinfo: str,
        setup: dict,
    ) -> int:
        """The id of experiment ``name``, created if new.

        Raises:
            ValueError: it exists with another time limit or iteration budget (its runs would
                not be comparable; use another database or sweep name).
        """
        row = self.conn.execute(
            "SELECT id, timelimit, maxiterations, runcount FROM experiments WHERE name = ?",
            (name,),
        ).fetchone()
        if row is not None:
            eid, tl, mi, rc = row
            if tl != timelimit or mi != maxiterations:
                raise ValueError(
                    f"{self.path}: experiment {name!r} was run with time limit {tl} s and "
                    f"max iterations {mi}, not {timelimit} and {maxiterations}; use another "
                    "--db or --name"
                )
            if runcount > (rc or 0):
                with self.conn:
                    self.conn.execute(
                        "UPDATE experiments SET runcount=? WHERE id=?", (runcount, eid)
                    )
            return int(eid)
        with self.conn:
            cur = self.conn.execute(
                "INSERT INTO experiments (name, totaltime, timelimit, memorylimit, runcount, "
                "version, hostname, cpuinfo, date, seed, setup, scenario, robots, obstacles, "
                "density, planar, maxiterations) VALUES (?, 0, ?, 0, ?, ?, ?, ?, ?, 0, ?, ?, ?, "
                "?, ?, ?, ?)",
                (
                    name,
                    timelimit,
                    runcount,
                    version,
                    socket.gethostname(),
                    cpuinfo,
                    datetime.now(timezone.utc).isoformat(timespec="seconds"),
                    json.dumps(setup),
                    scenario,
                    info["robots"],
                    info["obstacles"],
                    info["density"],
                    info["planar"],
                    maxiterations,
                ),
            )
        return int(cur.lastrowid)

    def planner(self, name: str, settings: dict) -> int:
        """The id of planner config ``name``, created if new."""
        row = self.conn.execute("SELECT id FROM plannerConfigs WHERE name = ?", (name,)).fetchone()
        if row is not None:
            return int(row[0])
        with self.conn:
            cur = self.conn.execute(
                "INSERT INTO plannerConfigs (name, settings) VALUES (?, ?)",
                (name, json.dumps(settings)),
            )
        return int(cur.lastrowid)

    def done(self, experiment_id: int, planner_id: int) -> set[int]:
        """Seeds already recorded for this experiment and planner."""
        rows = self.conn.execute(
            "SELECT seed FROM runs WHERE experimentid = ? AND plannerid = ?",
            (experiment_id, planner_id),
        )
        return {int(r[0]) for r in rows}

    def add_run(self, experiment_id: int, planner_id: int, record: dict, progress: Iterable = ()):
        """Insert one run (a :func:`baselines.bench.runner.run_one` record) and its progress."""
        rec = dict(record)
        rec["status"] = STATUS_VALUE[rec["status"]]
        if isinstance(rec.get("stats"), dict):
            rec["stats"] = json.dumps(rec["stats"])
        keys = [k for k in RUN_COLUMNS if k in rec]
        sql = (
            f"INSERT INTO runs (experimentid, plannerid, {', '.join(map(_q, keys))}) "
            f"VALUES (?, ?, {', '.join('?' * len(keys))})"
        )
        with self.conn:
            cur = self.conn.execute(sql, [experiment_id, planner_id, *(rec[k] for k in keys)])
            rid = cur.lastrowid
            self.conn.executemany(
                'INSERT OR IGNORE INTO progress (runid, time, iterations, "graph states") '
                "VALUES (?, ?, ?, ?)",
                [(rid, t, p.get("iterations"), p.get("graph states")) for t, p in progress],
            )
            self.conn.execute(
                "UPDATE experiments SET totaltime = totaltime + ? WHERE id = ?",
                (rec.get("wall time") or 0.0, experiment_id),
            )
        return rid

    # ------------------------------------------------------------------ reading

    def runs(self, experiment: str | None = None) -> list[dict]:
        """Every run joined with its experiment and planner, as dicts (``status`` by name)."""
        sql = (
            "SELECT e.name AS experiment, e.scenario, e.robots, e.obstacles, e.density, "
            "e.planar, e.timelimit, p.name AS planner, r.* FROM runs r "
            "JOIN experiments e ON r.experimentid = e.id "
            "JOIN plannerConfigs p ON r.plannerid = p.id"
        )
        args: tuple = ()
        if experiment is not None:
            sql += " WHERE e.name LIKE ?"
            args = (experiment,)
        cur = self.conn.execute(sql + " ORDER BY e.id, p.id, r.seed", args)
        names = [d[0] for d in cur.description]
        out = []
        for row in cur:
            d = dict(zip(names, row, strict=True))
            d["status"] = STATUS.get(d["status"], ("unknown",))[0]
            out.append(d)
        return out
