"""``python -m commserver``: the same as the ``commserver`` command."""

import sys

from commserver.cli import main

sys.exit(main())
