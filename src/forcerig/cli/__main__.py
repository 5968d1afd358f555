"""``python -m forcerig.cli``: the ``forcerig`` command."""

import sys

from . import main

sys.exit(main())
