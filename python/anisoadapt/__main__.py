"""``python -m anisoadapt``: the command line (see `anisoadapt.cli`)."""

import sys

from anisoadapt.cli import main

sys.exit(main())
