"""``python -m armtraj``: the command line, the same as the ``armtraj`` script."""

import sys

from armtraj.cli.app import main

if __name__ == "__main__":
    sys.exit(main())
