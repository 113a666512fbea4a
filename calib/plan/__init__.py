"""Planning a campaign before measuring (``medrue plan``, docs/PLANNING.md).

- :mod:`calib.plan.programs`: the robot programs of the reference design, checked on robots
  that differ from the nominal by as much as a real one does;
- :mod:`calib.plan.design`: the end-effector poses chosen for their information (I-optimal);
- :mod:`calib.plan.predict`: what the plan will achieve, by the pipeline's own identification
  of the plan measured on a simulated nominal robot;
- :mod:`calib.plan.make`: the plan of a campaign folder, and ``--augment``;
- :mod:`calib.plan.sheets`: the files ``medrue plan`` writes.

This package imports nothing at its top, so that the simulator can use its programs.
"""
