"""``python -m pinadapt.cli``: the command line."""

import sys

from pinadapt.cli import main

sys.exit(main())
