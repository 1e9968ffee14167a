"""``python -m recovery_drake`` runs the command line (from _entry's first lines)."""

import sys

from recovery_drake._entry import main

sys.exit(main())
