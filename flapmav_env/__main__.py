"""``python -m flapmav_env`` is the ``flapmav`` command."""

from .cli import main

raise SystemExit(main())
