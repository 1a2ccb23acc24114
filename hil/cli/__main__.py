"""python -m hil.cli: the hil-bench command line."""

import sys

from hil.cli import main

sys.exit(main())
