"""``python -m pkm_tools.cli``: the ``pkm`` command."""
from . import main

raise SystemExit(main())
