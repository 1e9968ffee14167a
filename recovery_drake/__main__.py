"""``python -m recovery_drake`` runs the command line."""

import sys

from recovery_drake.cli import run_command

sys.exit(run_command())
