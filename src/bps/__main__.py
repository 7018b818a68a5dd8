"""`python -m bps` is the `bps` command."""

import sys

from bps.cli import main

sys.exit(main())
