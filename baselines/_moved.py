"""The module names of the flat layout (before the rooms), kept for one release.

``import baselines.trrt`` still works and gives the very module ``baselines.planning.trrt``
(same object, so monkeypatching either name patches both), with a ``DeprecationWarning`` that
names the new home. Remove this file in the release after the one that introduced the rooms.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys
import warnings

#: old module name -> new module name
MOVED: dict[str, str] = {
    **{
        f"baselines.{m}": f"baselines.planning.{m}"
        for m in (
            "space validity cost sampling tree trrt atrrt neb shortcut trajectory guide "
            "pipeline result plots"
        ).split()
    },
    **{
        f"baselines.{m}": f"baselines.policies.{m}"
        for m in ("expert", "controllers", "policy_nets")
    },
    **{
        f"baselines.{m}": f"baselines.data.{m}"
        for m in ("demos", "demos_worker", "evaluate", "parallel")
    },
    "baselines.demos_cli": "baselines.cli.demos",
    "baselines.evaluate_cli": "baselines.cli.evaluate",
    "baselines.bench.cli": "baselines.cli.bench",
}


class _Alias(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    def find_spec(self, fullname, path=None, target=None):
        if fullname not in MOVED:
            return None
        return importlib.util.spec_from_loader(fullname, self)

    def create_module(self, spec):
        new = MOVED[spec.name]
        warnings.warn(
            f"{spec.name} moved to {new}; the old name goes in the next release",
            DeprecationWarning,
            stacklevel=2,
        )
        return importlib.import_module(new)

    def exec_module(self, module):  # the target module is already executed
        pass


def install() -> None:
    if not any(isinstance(f, _Alias) for f in sys.meta_path):
        sys.meta_path.append(_Alias())
