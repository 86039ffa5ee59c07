"""The policies room: what acts in an environment.

:mod:`.expert` (the planner as an expert policy), :mod:`.controllers` (reactive controllers and
privileged teachers), :mod:`.policy_nets` (the learned networks and the ``policy.pt`` format),
:mod:`.shield` and :mod:`.dither` (wrappers of any policy: the safety filter, and random pushes
for robots that have stalled).

Imports :mod:`baselines.planning` and :mod:`gcm_env`; never :mod:`baselines.data`,
:mod:`baselines.bench` or :mod:`baselines.cli`.
"""
