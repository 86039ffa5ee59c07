"""Imported by the fork server of :func:`baselines.data.parallel.run_tasks` (its preload): runs
the initializers the parent named, so that every task's process is forked warm."""

from __future__ import annotations

from baselines.data.parallel import initialize_from_env

initialize_from_env()
