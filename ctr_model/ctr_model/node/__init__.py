"""The model node and its parts (ROS 2; nothing here is imported by ``mechanics`` or ``reading``).

* ``model_node``: the node (``main``), solving every accepted command and publishing the
  prediction, the predicted disk reading, markers and diagnostics;
* ``command_intake``: its latest-wins intake of commands;
* ``markers``: the tube markers (geometry from ``ctr_model.tube_geometry``);
* ``diagnostics``: its diagnostics status;
* ``tube_parameters``: the tube parameters every node that models the tubes declares (the
  model node, the rig driver, the twist controller);
* ``reading_parameters``: the ``reading.*`` parameters of the model node and the twist
  controller.
"""
