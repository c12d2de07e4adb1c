"""``python -m gac_runtime``: the `gac` command."""

import sys

from gac_runtime.cli import main

sys.exit(main())
