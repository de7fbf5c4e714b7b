"""``python -m monolithic_fsi COMMAND ...``: the same as ``monolithic-fsi COMMAND ...``."""
import sys

from .commands import main

sys.exit(main())
