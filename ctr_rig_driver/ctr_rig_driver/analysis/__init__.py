"""Analysis of recorded experiments: pairing a bag into steps (``steps``), statistics
(``statistics``), the elastic calibration ``model -/+ h`` (``calibration``) and the reading
model's (``reading_calibration``), figures (``plots``), the tube render (``render``), the
report that writes them all (``report``) and the commands (``cli``, ``__main__``). It knows
nothing of the runner.
"""
