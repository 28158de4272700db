"""``python -m fleet``: the same as the ``fleet`` command (how ``fleet run`` starts components)."""

import sys

from fleet import lifecycle

lifecycle.install()   # before the heavy imports: an early SIGTERM becomes a clean stop

from fleet.cli import main  # noqa: E402

sys.exit(main())
