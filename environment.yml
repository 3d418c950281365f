# Conda environment for cdprlib: the same dependencies as pyproject.toml
# ([project] dependencies plus the `test` and `book` extras), each pinned to the version
# of the lock constraints.txt (what pip installs with `make venv`, and what the tests and
# the book were last run with). After `make lock`, pin the new versions here too.
# tests/test_environment.py checks that the names agree with pyproject.toml and the
# versions with the lock; change them together.
#
#   conda env create -f environment.yml && conda activate cdprlib
name: cdprlib
channels:
  - conda-forge
dependencies:
  - python>=3.10
  - pip
  # runtime
  - numpy==2.4.6
  - scipy==1.17.1
  - sympy==1.14.0
  - matplotlib==3.11.2
  - pandas==3.1.2
  - tqdm==4.70.1
  - distributed==2026.11.0  # conda-forge's distributed pulls in dask-core, as pip's pulls in dask
  - threadpoolctl==3.8.0
  - tomli        # pyproject: only for python_version<'3.11', so not in the lock (made on 3.11)
  # test extra
  - pytest==9.2.0
  - hypothesis==6.173.2
  # book extra (Jupyter Book 1.x)
  - jupyter-book==1.0.4.post1
  - numpydoc==1.11.0  # the API reference renders the numpy-style docstrings with it
  - pip:
      - sphinx-mathjax-offline==0.0.2   # not on conda-forge
      - -e .                     # cdprlib itself
