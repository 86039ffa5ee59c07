"""BenchMARL's command line with the GCM tasks registered (every BenchMARL override works):

    python -m gcm_env.benchmarl.run algorithm=mappo task=gcm/open
    python -m gcm_env.benchmarl.run -m algorithm=mappo,ippo task=gcm/open,gcm/corridor seed=0,1

It adds this package's config folder (``conf/task/gcm/*.yaml``) to hydra's search path and runs
``benchmarl.run.hydra_experiment``.
"""

from __future__ import annotations

import sys

from gcm_env.benchmarl import CONF_DIR  # registers the tasks with BenchMARL


def main(argv: list[str] | None = None) -> None:
    args = list(sys.argv[1:] if argv is None else argv)
    if not any(a.startswith("hydra.searchpath") for a in args):
        args.append(f"hydra.searchpath=[file://{CONF_DIR}]")
    sys.argv = [sys.argv[0], *args]
    from benchmarl.run import hydra_experiment

    hydra_experiment()


if __name__ == "__main__":
    main()
