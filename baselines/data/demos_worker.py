"""The worker function of ``gcm demos`` (and of the expert benchmark), warm on import.

:func:`baselines.data.parallel.run_tasks` starts each task in a process forked from a server that
has imported the task function's module. Importing this module runs one tiny expert episode, so
every compiled kernel of the model, the dynamics and the planner is already in memory when a
worker is forked: each episode then costs its own planning and stepping only, instead of also
loading a few seconds of compiled code.
"""

from __future__ import annotations

from baselines.data.demos import EpisodeRecord, record_episode
from baselines.planning.pipeline import PipelineConfig
from baselines.policies.expert import ExpertConfig, install_reference

__all__ = ["record_task"]


def record_task(task: tuple) -> EpisodeRecord:
    """One episode: ``task = (env_id, env_kwargs, seed, expert_config[, reference])``.

    ``reference``: ``(key, trajectory)`` of :meth:`ExpertPolicy.shared_reference`, planned once
    by the caller for ``reference="shared"`` (a worker whose scenario differs plans its own).
    """
    env_id, env_kwargs, seed, expert = task[:4]
    if len(task) > 4 and task[4] is not None:
        install_reference(*task[4])
    return record_episode(env_id, seed, env_kwargs=env_kwargs, expert=expert)


def _warm_up() -> None:
    tiny = ExpertConfig(
        pipeline=PipelineConfig(
            time_limit=None, max_iterations=2_000, neb_iters=1, shortcut_iters=5
        )
    )
    record_episode("gcm_env/Open-v1", 0, env_kwargs={"max_episode_steps": 5}, expert=tiny)


_warm_up()
