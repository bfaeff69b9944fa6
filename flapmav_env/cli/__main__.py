"""``python -m flapmav_env.cli`` is the ``flapmav`` command too."""

from . import main

raise SystemExit(main())
