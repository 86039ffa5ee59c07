"""The data room: many episodes at once.

:mod:`.parallel` (the process / Ray backend), :mod:`.demos` and :mod:`.demos_worker`
(demonstration datasets in Minari's format), :mod:`.evaluate` (controllers and policies on
held-out seeds).

Imports :mod:`baselines.policies`, :mod:`baselines.planning` and :mod:`gcm_env`; never
:mod:`baselines.bench` or :mod:`baselines.cli`.
"""
