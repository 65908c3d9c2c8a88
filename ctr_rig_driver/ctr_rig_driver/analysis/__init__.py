"""Analysis of recorded experiments: pairing a bag into steps (``steps``), statistics
(``statistics``), calibration (``calibration``), figures (``plots``), the report that writes
them all (``report``) and the commands (``cli``). It knows nothing of the runner.
"""
