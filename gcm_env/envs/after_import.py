"""Run a function once a top-level module has been imported (now, if it already is).

``import gcm_env`` must register the environment ids with Gymnasium and PettingZoo, yet a core
import (``gcm_env.scenario`` runs ``gcm_env/__init__`` too) must load neither, and Gymnasium
1.x loads no plugin entry points. So the registration waits for the library: a finder at the
head of ``sys.meta_path`` lets the usual finders locate the module, then runs the function right
after the module's own code, before the import returns. Nothing else changes: the module keeps
its own loader and spec, and the finder leaves ``sys.meta_path`` once nothing is pending.
"""

from __future__ import annotations

import sys
import warnings
from collections.abc import Callable
from importlib.abc import Loader, MetaPathFinder
from importlib.machinery import ModuleSpec
from types import ModuleType

__all__ = ["call_after_import"]


def call_after_import(name: str, action: Callable[[], None]) -> None:
    """Call ``action()`` now if module ``name`` is imported, else right after its import.

    A failing ``action`` warns instead of failing the import of ``name``.
    """
    if name in sys.modules:
        _run(name, action)
        return
    _FINDER.pending.setdefault(name, []).append(action)
    if _FINDER not in sys.meta_path:
        sys.meta_path.insert(0, _FINDER)


def _run(name: str, action: Callable[[], None]) -> None:
    try:
        action()
    except Exception as e:  # noqa: BLE001 - the user's import of `name` must still succeed
        what = getattr(action, "__name__", repr(action))
        warnings.warn(
            f"gcm_env: {what} after importing {name} failed: {e!r}", RuntimeWarning, stacklevel=3
        )


class _AfterImportFinder(MetaPathFinder):
    def __init__(self) -> None:
        self.pending: dict[str, list[Callable[[], None]]] = {}

    def find_spec(
        self, fullname: str, path: object, target: ModuleType | None = None
    ) -> ModuleSpec | None:
        if fullname not in self.pending:
            return None
        for finder in sys.meta_path:  # the finders that would have found it without us
            if finder is self or not hasattr(finder, "find_spec"):
                continue
            spec = finder.find_spec(fullname, path, target)
            if spec is not None:
                break
        else:
            return None
        if spec.loader is None or not hasattr(spec.loader, "exec_module"):
            return spec  # a namespace package or an old-style loader: left alone
        # the actions stay pending until the module runs: importlib.util.find_spec("pettingzoo")
        # (an availability check) must not use them up
        spec.loader = _ThenCall(spec.loader, fullname, self)
        return spec

    def take(self, name: str) -> list[Callable[[], None]]:
        """The actions pending for ``name``, no longer pending; leaves when none are left."""
        actions = self.pending.pop(name, [])
        if not self.pending and self in sys.meta_path:
            sys.meta_path.remove(self)
        return actions

    def give_back(self, name: str, actions: list[Callable[[], None]]) -> None:
        """Pending again (the module's import failed: a later import runs them)."""
        if actions:
            self.pending.setdefault(name, [])[:0] = actions
            if self not in sys.meta_path:
                sys.meta_path.insert(0, self)


class _ThenCall(Loader):
    """The module's own loader, then the actions pending for it."""

    def __init__(self, loader: Loader, name: str, finder: _AfterImportFinder) -> None:
        self._loader, self._name, self._finder = loader, name, finder

    def create_module(self, spec: ModuleSpec) -> ModuleType | None:
        return self._loader.create_module(spec)

    def exec_module(self, module: ModuleType) -> None:
        # the module keeps its real loader (resources, reloads, introspection)
        module.__loader__ = self._loader
        if module.__spec__ is not None:
            module.__spec__.loader = self._loader
        actions = self._finder.take(self._name)
        try:
            self._loader.exec_module(module)
        except BaseException:
            self._finder.give_back(self._name, actions)
            raise
        for action in actions:
            _run(self._name, action)


_FINDER = _AfterImportFinder()
