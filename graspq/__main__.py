"""``python -m graspq``: the same command line as the ``graspq`` script."""

from graspq.cli import main

raise SystemExit(main())
