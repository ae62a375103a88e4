"""``python -m loopsweep`` — the same as the ``loopsweep`` command."""

import sys

from .cli.main import main

sys.exit(main())
