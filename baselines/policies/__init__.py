"""The policies room: what acts in an environment.

:mod:`.expert` (the planner as an expert policy), :mod:`.controllers` (reactive controllers and
privileged teachers), :mod:`.policy_nets` (the learned networks and the ``policy.pt`` format).

Imports :mod:`baselines.planning` and :mod:`gcm_env`; never :mod:`baselines.data`,
:mod:`baselines.bench` or :mod:`baselines.cli`.
"""
