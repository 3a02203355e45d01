"""``python -m ballscrew_sim {openloop,spectrum,identify} ...``."""
import sys

from ballscrew_sim.cli import main

sys.exit(main())
