"""``python -m ctr_rig_driver.experiment``: the ``experiment`` command."""
import sys

from .cli import main

sys.exit(main())
