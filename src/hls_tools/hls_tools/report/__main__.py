"""``python -m hls_tools.report``: the same as ``hls report``."""

import sys

from .cli import main

sys.exit(main())
