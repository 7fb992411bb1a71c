"""`python -m monopod.cli ...` runs the `monopod` command."""

import sys

from . import main

sys.exit(main())
