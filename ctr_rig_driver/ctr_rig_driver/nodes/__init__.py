"""The nodes: the rig driver, the twist controller and the recorder (each ``python -m``-runnable)."""
