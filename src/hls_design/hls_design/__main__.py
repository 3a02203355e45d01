"""``python -m hls_design``: same as ``hls design``."""

import sys

from .cli import main

sys.exit(main())
