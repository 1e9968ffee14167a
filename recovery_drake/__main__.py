"""``python -m recovery_drake`` runs the command line."""

import sys

from recovery_drake.cli import main

sys.exit(main())
