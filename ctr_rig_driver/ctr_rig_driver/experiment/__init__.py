"""Experiments: the protocol (``protocol``), the processes it brings up (``processes``),
the runner's link to the rig (``rig_link``), what a fault makes it do (``faults``), one run
and its record (``run``), the command line (``cli``) and its progress display
(``progress``).
"""
