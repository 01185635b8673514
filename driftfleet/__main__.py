"""``python -m driftfleet``: the ``driftfleet`` command."""

from driftfleet.cli import main

raise SystemExit(main())
