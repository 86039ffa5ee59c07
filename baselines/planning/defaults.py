"""The settings that several stages share, each given once.

Every user reads its default from here: :func:`~baselines.planning.pipeline.build_problem`,
:class:`~baselines.planning.pipeline.PipelineConfig` (and through it the expert),
:class:`~baselines.planning.validity.ValidityChecker`, the corner-blend check of
:func:`~baselines.planning.trajectory.blended_trajectory`, the benchmark harness (its runs, its
path check, the OMPL peer) and the ``gcm plan`` / ``gcm bench`` flags. NEB and the shortcutter
have no copy: they read both from the checker they are given. The simplifier's budgets are
here too, for :class:`~baselines.planning.simplify.SimplifyConfig`,
:class:`~baselines.planning.shortcut.ShortcutParams`, ``PipelineConfig`` and ``gcm plan``.

Plain numbers, no imports: the command line reads them without loading the model.
"""

from __future__ import annotations

__all__ = ["MARGIN", "NEB_ITERS", "RESOLUTION", "SHORTCUT_ITERS", "SHORTCUT_ROUNDS"]

#: Clearance the planner keeps from every bound of the scenario, m (x, y and z; x, y on a
#: planar scenario). 0 plans up to the bounds (the paper's setting).
MARGIN = 0.05

#: Validity checking resolution: the largest motion of any robot between two checked
#: configurations of a local path, m (docs/gcm-model.md section 3).
RESOLUTION = 0.05

#: NEB sweeps of every NEB stage of the simplifier.
NEB_ITERS = 10

#: Random shortcut attempts of one shortcutting run (one round of the simplifier).
SHORTCUT_ITERS = 600

#: Rounds of shortcutting, each followed by NEB, in the simplifier.
SHORTCUT_ROUNDS = 2
