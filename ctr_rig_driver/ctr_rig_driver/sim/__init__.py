"""The simulated rig: a plain-Python stand-in for the hardware (docs/model.md §9). No ROS.

``parameters`` (the plant's parameters, described once, and the runner's ``--plant-param``
overrides), ``actuators`` (indexer, ball screw, disk), ``hysteresis`` (the disk's friction
and NiTi hysteresis, stick-slip noise), ``contact`` (the moment-friction shape at the distal
contact) and ``plant`` (the rig put together, and offline sweeps).
"""
