# Software of every rule (for --software-deployment-method conda). Without it, the rules
# run in the Python environment snakemake runs in: the .venv of scripts/setup_and_run.sh.
channels:
  - conda-forge
  - nodefaults
dependencies:
  - python =3.11
  - pip
  - pip:
      - -r ../../requirements.txt
