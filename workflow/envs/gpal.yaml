# Conda environment for `snakemake --sdm conda` users. The supported install is the
# virtual environment of README.md (pip + environment.lock); this mirrors it.
channels:
  - conda-forge
dependencies:
  - python=3.11
  - pip
  - pip:
      - --extra-index-url https://download.pytorch.org/whl/cpu
      - -r ../../environment.lock
      - -e ../..
