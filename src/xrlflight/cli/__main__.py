"""`python -m xrlflight.cli`: the same as the `xrlflight` command."""

import sys

from xrlflight.cli import main

sys.exit(main())
