"""What the tests share: paths, simulated campaigns, the one way to run Snakemake, shared runs.

- :mod:`tests.support.paths`: the repository's folders and files the tests read.
- :mod:`tests.support.shared`: things made once per pytest session, across xdist workers.
- :mod:`tests.support.campaigns`: simulated campaigns with their truth and what was identified.
- :mod:`tests.support.workflow`: project copies, the snakemake command, its outputs and plans,
  and the finished run of the fixture that every workflow test starts from.
- :mod:`tests.support.corpus`: the bad campaign folders (the fixture with one defect each).
- :mod:`tests.support.fixture_numbers`, :mod:`tests.support.reference_fits`: the fixture's
  snapshot and the reference data of the fits.

No test module imports from another test module: what two need lives here.
"""
