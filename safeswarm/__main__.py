"""``python -m safeswarm``: the ``safeswarm`` command (:func:`safeswarm.cli.main`)."""

import sys

from safeswarm.cli import main

sys.exit(main())
