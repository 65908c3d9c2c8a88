"""``python -m ctr_rig_driver.analysis BAG``: the ``analyze`` command."""
import sys

from .cli import analyze_main

sys.exit(analyze_main())
