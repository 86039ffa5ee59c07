"""Deprecated name of ``train/ppo.py`` (kept so older commands keep working).

Translates the old flags (``--net-arch`` -> ``--hidden``, ``--start-noise X`` ->
``--env-kwargs "{start_noise: X}"``; ``--env-id`` defaulted to ``gcm_env/Academic-v0``) and runs
:func:`train.ppo.main`. New work: ``python train/ppo.py --help``.
"""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from train import ppo  # noqa: E402


def translate(argv: list[str]) -> list[str]:
    """The ``train/ppo.py`` arguments equivalent to the old script's ``argv``."""
    out, noise, i = [], "0.1", 0
    while i < len(argv):
        a = argv[i]
        if a == "--start-noise":
            noise, i = argv[i + 1], i + 2
            continue
        out.append("--hidden" if a == "--net-arch" else a)
        i += 1
    if "--env-id" not in out:
        out += ["--env-id", "gcm_env/Academic-v0"]
    return [*out, "--env-kwargs", f"{{start_noise: {noise}}}"]


if __name__ == "__main__":
    warnings.warn("train/ppo_centralised.py is now train/ppo.py", DeprecationWarning, stacklevel=1)
    ppo.main(translate(sys.argv[1:]))
