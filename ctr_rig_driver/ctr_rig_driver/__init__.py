"""The rig and its experiments.

* ``rig``: units and the settle rule every part agrees on;
* ``elastic``: the core's twist for any tubes, joints and tip load, along a path (no ROS);
* ``sim``: the simulated rig, no ROS; ``control``: the twist loop and its settle rule, no ROS;
* ``nodes``: the rig driver, the twist controller and the recorder (ROS 2);
* ``bag``: reading bags back, the recorder's loss accounting, writing them;
* ``experiment``: the runner (protocol, processes, the link to the rig, faults, resets, runs);
* ``analysis``: steps from a bag, statistics, calibration, figures, report, commands;
* ``demo``: ``make demo``.
"""
