"""The results store: where every artifact of a campaign and of the fleet lives.

- :mod:`calib.store.paths`: the layout below ``results/``, ``reports/`` and ``logs/`` (no
  pandas, no pyarrow: the workflow reads it at every start);
- :mod:`calib.store.calibration`: a calibrated campaign read back from its results folder, for a
  program of the calibrated robot (``medrue compensate``).
"""
