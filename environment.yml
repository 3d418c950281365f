# Conda environment for cdprlib: the same dependencies as pyproject.toml
# ([project] dependencies plus the `test` and `book` extras).
# tests/test_environment.py checks that the two lists agree; change both together.
#
#   conda env create -f environment.yml && conda activate cdprlib
name: cdprlib
channels:
  - conda-forge
dependencies:
  - python>=3.10
  - pip
  # runtime
  - numpy
  - scipy
  - sympy
  - matplotlib
  - pandas
  - tqdm
  - distributed  # conda-forge's distributed pulls in dask-core, as pip's pulls in dask
  - threadpoolctl
  - tomli        # pyproject: only for python_version<'3.11'; harmless on newer Pythons
  # test extra
  - pytest
  - hypothesis
  # book extra
  - jupyter-book>=1.0,<2
  - numpydoc     # the API reference renders the numpy-style docstrings with it
  - pip:
      - sphinx-mathjax-offline   # not on conda-forge
      - -e .                     # cdprlib itself
