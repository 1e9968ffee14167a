"""``python -m recovery_drake`` runs the command line (from _entry's first lines)."""

from recovery_drake._entry import main

raise SystemExit(main())
