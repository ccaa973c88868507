"""``python -m viscompass``: the ``viscompass`` command."""

from .cli import main

raise SystemExit(main())
