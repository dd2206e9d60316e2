# Software of every rule: the tropobound package and its dependencies (pyproject.toml).
# `python3 dev.py run` installs exactly this into .venv from PyPI; this file lets
# `snakemake --software-deployment-method conda` build the same environment.
channels:
  - conda-forge
dependencies:
  - python>=3.11
  - pip
  - pip:
      - -e ../..
