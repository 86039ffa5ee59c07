"""The planning room: the paper's planner and everything it needs, nothing it does not.

OMPL's split: :mod:`.defaults` (the settings several stages share, each given once),
:mod:`.space` (the configuration space), :mod:`.validity` (configuration and local-path
validity), :mod:`.cost` (the objective), :mod:`.sampling` (shooting functions), :mod:`.tree`
(the search tree), :mod:`.result` (what a planner returns), :mod:`.trrt` and :mod:`.atrrt` (the
planners, which see no obstacle and import no fcl), :mod:`.neb` and :mod:`.shortcut` (path
simplification, both run by :mod:`.simplify`), :mod:`.trajectory` (time laws), :mod:`.guide`
(the planar workspace guide), :mod:`.pipeline` (a scenario's GCM model wired into all of them)
and :mod:`.plots` (the paper's figures of one plan).

Imports only :mod:`gcm_env`'s core (scenario, geometry, connectivity), never another room of
:mod:`baselines`.
"""
