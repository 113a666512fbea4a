"""The results store: where every artifact of a campaign and of the fleet lives.

- :mod:`calib.store.paths`: the layout below ``results/``, ``reports/`` and ``logs/`` (no
  pandas, no pyarrow: the workflow reads it at every start).
"""
