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
import math
import reprlib
import socket
import sqlite3
from collections.abc import Iterable
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["RUN_COLUMNS", "STATUS", "BenchDB", "plain_json"]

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


_MAX_TEXT = 100_000  # characters of a message or of the statistics' JSON
_MAX_PROGRESS = 10_000  # progress rows of one run


def plain_json(x: Any, depth: int = 0) -> Any:
    """``x`` as JSON data, whatever it is: sets become (sorted) lists, numpy values Python
    ones, NaN and infinity None, keys strings, anything else (or nested beyond 32 levels) its
    bounded ``repr``."""
    if depth > 32:
        return reprlib.repr(x)
    if x is None or isinstance(x, (bool, str)):
        return x
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, np.bool_):
        return bool(x)
    if isinstance(x, np.ndarray) and x.size <= _MAX_TEXT:
        return plain_json(x.tolist(), depth + 1)
    if isinstance(x, dict):
        return {str(k): plain_json(v, depth + 1) for k, v in list(x.items())[:_MAX_TEXT]}
    if isinstance(x, (set, frozenset)):
        items = [plain_json(v, depth + 1) for v in list(x)[:_MAX_TEXT]]
        try:
            return sorted(items)
        except TypeError:  # mixed kinds: their repr orders them
            return sorted(items, key=repr)
    if isinstance(x, (list, tuple)):
        return [plain_json(v, depth + 1) for v in list(x)[:_MAX_TEXT]]
    return reprlib.repr(x)


def _column_value(sql_type: str, v: Any) -> Any:
    """``v`` as a value of a column of ``sql_type`` (None where it is not one)."""
    if v is None:
        return None
    if sql_type == "TEXT":
        if isinstance(v, str):
            return v[:_MAX_TEXT]
        text = json.dumps(plain_json(v))
        return text if len(text) <= _MAX_TEXT else json.dumps({"truncated": text[:_MAX_TEXT]})
    if sql_type == "BOOLEAN":
        return int(bool(v)) if isinstance(v, (bool, np.bool_, int, np.integer)) else None
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.integer, np.floating)):
        return None
    if sql_type == "INTEGER":
        if isinstance(v, (float, np.floating)) and not (math.isfinite(v) and float(v).is_integer()):
            return None
        n = int(v)
        return n if -(2**63) <= n < 2**63 else None
    return float(v) if math.isfinite(float(v)) else None  # REAL


def _progress_rows(progress: Iterable) -> list[tuple]:
    """``(time, iterations, graph states)`` rows of a run's progress; malformed entries dropped."""
    rows = []
    try:
        for item in progress:
            if len(rows) >= _MAX_PROGRESS:
                break
            try:
                t, p = item
            except (TypeError, ValueError):
                continue
            t = _column_value("REAL", t)
            if t is None or not isinstance(p, dict):
                continue
            rows.append((t, _column_value("INTEGER", p.get("iterations")),
                         _column_value("INTEGER", p.get("graph states"))))  # fmt: skip
    except TypeError:  # not iterable
        return []
    return rows


class BenchDB:
    """An open results database (created with the schema when new).

    Args:
        path: the SQLite file.
    """

    def __init__(self, path: str | Path, *, readonly: bool = False) -> None:
        self.path = Path(path)
        self.readonly = readonly
        if self.path.exists() and not self.path.is_file():
            raise ValueError(f"{self.path}: not a regular file")
        if readonly and not self.path.is_file():
            raise ValueError(f"{self.path}: no such database")
        if not readonly:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        try:
            if readonly:  # a report never writes: no table, no journal, no empty file made up
                uri = self.path.resolve().as_uri() + "?mode=ro"
                self.conn = sqlite3.connect(uri, uri=True)
            else:
                self.conn = sqlite3.connect(str(self.path))
            self.conn.execute("PRAGMA foreign_keys = ON")
            tables = self._tables()
            if tables or readonly:
                self._check_schema(tables)
            if not readonly:
                self._create()
        except sqlite3.DatabaseError as exc:
            self._close_quietly()
            raise ValueError(f"{self.path}: not a benchmark database ({exc})") from exc
        except ValueError:
            self._close_quietly()
            raise

    def _close_quietly(self) -> None:
        conn = getattr(self, "conn", None)
        if conn is not None:
            conn.close()

    def _tables(self) -> dict[str, set[str]]:
        """Table name -> column names of the file (empty: a new or empty database)."""
        rows = self.conn.execute("SELECT name FROM sqlite_master WHERE type='table'")
        names = [r[0] for r in rows]
        return {
            n: {r[1] for r in self.conn.execute(f"PRAGMA table_info({_q(n)})")}
            for n in names
            if not n.startswith("sqlite_")
        }

    def _check_schema(self, tables: dict[str, set[str]]) -> None:
        """Refuse a database of another schema (before anything is written to it)."""
        need = {
            "experiments": {
                "id",
                "name",
                "timelimit",
                "maxiterations",
                "runcount",
                "scenario",
                "robots",
                "obstacles",
                "density",
                "planar",
            },  # fmt: skip
            "plannerConfigs": {"id", "name", "settings"},
            "runs": {"id", "experimentid", "plannerid", *RUN_COLUMNS},
        }
        if not tables:
            raise ValueError(f"{self.path}: not a benchmark database (no tables)")
        for table, cols in need.items():
            if table not in tables:
                raise ValueError(f"{self.path}: not a benchmark database (no {table} table)")
            missing = sorted(cols - tables[table])
            if missing:
                raise ValueError(
                    f"{self.path}: not a benchmark database of this version "
                    f"({table} lacks {', '.join(missing[:5])})"
                )
        (verdict,) = self.conn.execute("PRAGMA quick_check(1)").fetchone()
        if verdict != "ok":
            raise ValueError(f"{self.path}: damaged database ({' '.join(str(verdict).split())})")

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
        """Seeds already recorded for this experiment and planner; a crash is not done (OMPL's
        benchmark reruns the runs that failed to run), so a resumed sweep runs it again."""
        rows = self.conn.execute(
            "SELECT seed FROM runs WHERE experimentid = ? AND plannerid = ? AND status != ?",
            (experiment_id, planner_id, STATUS_VALUE["crash"]),
        )
        return {int(r[0]) for r in rows}

    def add_run(self, experiment_id: int, planner_id: int, record: dict, progress: Iterable = ()):
        """Insert one run (a :func:`baselines.bench.runner.run_one` record) and its progress.

        Every value is coerced to its column's type (a planner's statistics are whatever it
        returned: a set, an object, an integer beyond 64 bits); a recorded crash of the same
        seed is replaced.
        """
        rec = {k: _column_value(RUN_COLUMNS[k], record[k]) for k in RUN_COLUMNS if k in record}
        rec["status"] = STATUS_VALUE[record["status"]]
        keys = list(rec)
        sql = (
            f"INSERT INTO runs (experimentid, plannerid, {', '.join(map(_q, keys))}) "
            f"VALUES (?, ?, {', '.join('?' * len(keys))})"
        )
        with self.conn:
            self.conn.execute(
                "DELETE FROM runs WHERE experimentid = ? AND plannerid = ? AND seed = ? "
                "AND status = ?",
                (experiment_id, planner_id, rec.get("seed"), STATUS_VALUE["crash"]),
            )
            cur = self.conn.execute(sql, [experiment_id, planner_id, *(rec[k] for k in keys)])
            rid = cur.lastrowid
            self.conn.executemany(
                'INSERT OR IGNORE INTO progress (runid, time, iterations, "graph states") '
                "VALUES (?, ?, ?, ?)",
                [(rid, *row) for row in _progress_rows(progress)],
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
