"""``python -m egocomp``: the ``egocomp`` command."""

from .cli import main

raise SystemExit(main())
