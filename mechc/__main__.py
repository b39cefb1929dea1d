"""``python -m mechc``: the same as the ``mechc`` command."""

from ._entry import main

raise SystemExit(main())
