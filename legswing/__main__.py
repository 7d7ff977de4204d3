"""``python -m legswing``: the same command line as ``legswing``."""

import sys

from legswing.host.cli.main import main

sys.exit(main())
