"""``python -m pihyst.cli``: the command line."""

import sys

from ._commands import main

sys.exit(main())
