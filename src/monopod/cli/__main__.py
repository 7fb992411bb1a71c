"""`python -m monopod.cli ...` runs the `monopod` command."""

import sys

from . import main

if __name__ == "__main__":  # importing the module (a package walk) runs nothing
    sys.exit(main())
