"""``python -m pkm_tools.sweep`` = ``pkm sweep``."""
from .cli import main

raise SystemExit(main())
