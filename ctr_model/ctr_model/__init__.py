"""The model of the two-tube rig.

* ``mechanics``: the elastic model (``solve``, ``sweep``, ``TubeSet``, ``Jacobian``, ...), no ROS;
* ``reading``: what the disk reads, a history on the elastic twist, no ROS;
* ``params``: parameter files and node parameters -> TubeSet, no rclpy;
* ``tube_geometry``: the tubes' bodies along a centerline (markers and figures), no ROS;
* ``node``: the model node and its parts (ROS 2);
* ``__main__``: the command line, ``python -m ctr_model solve|sweep``.
"""
