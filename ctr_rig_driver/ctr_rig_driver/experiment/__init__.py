"""Experiments: the runner and what it is made of.

* ``protocol``: the inputs (paper, minor-loops, random), pure Python;
* ``processes``: the child processes it brings up, their logs, their take-down;
* ``rig_link``: the runner's node that commands the rig and watches it;
* ``faults``: what a dead node or a silent rig makes it do (``--on-fault``);
* ``input_path``: the input path since the last reset, by its dominant turning points;
* ``resets``: the part of a run that resets the rig's and the model's histories together;
* ``load``: a run's tip load from the options and the joints a protocol needs, checked;
* ``run``: one run, step by step; ``record``: what ``experiment.json`` holds;
* ``manual`` and ``manual_session``: the hand-operated rig (with ROS, and its protocol without);
* ``session``: the whole experiment from the checked command line to the analysed bag;
* ``cli`` and ``__main__``: the ``experiment`` command; ``progress``: its progress display;
* ``errors``: the ways an experiment ends early.
"""
