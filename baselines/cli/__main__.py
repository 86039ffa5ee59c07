"""``python -m baselines.cli``: the ``gcm`` command."""

from baselines.cli import main

raise SystemExit(main())
