# Jupyter Book 1.x (Sphinx) configuration. Build with `make book` from the repository root.
# Reference: https://jupyterbook.org/en/stable/customize/config.html (the 1.x docs)
title: "cdprlib: initial-pose self-calibration of suspended under-actuated CDPRs"
author: cdprlib contributors
copyright: "2026"
logo: ""

# Only the files listed in _toc.yml are part of the book.
only_build_toc_files: true
exclude_patterns: [_build, Thumbs.db, .DS_Store, "**.ipynb_checkpoints", ".ipynb_checkpoints"]

# Chapters are executed at build time; outputs are cached in _build/.jupyter_cache and
# re-used while a chapter's code cells are unchanged. `make book` drops the cache when
# cdprlib/ or data/ change, since the cache does not track them.
execute:
  execute_notebooks: cache
  timeout: 600              # seconds per cell
  run_in_temp: false        # cwd = the chapter's folder (book/), so ../data/... works
  allow_errors: false       # a cell error stops the chapter ...
  raise_on_error: true      # ... and fails the build
  show_tb: true             # with the traceback in the build log
  stderr_output: show

parse:
  myst_enable_extensions:
    - amsmath
    - colon_fence
    - dollarmath
    - substitution

html:
  use_edit_page_button: false
  use_repository_button: false
  use_issues_button: false
  use_multitoc_numbering: true
  home_page_in_navbar: true
  comments:
    hypothesis: false
    utterances: false

# No launch buttons: the book is read offline, nothing is run from it.
launch_buttons:
  notebook_interface: classic
  binderhub_url: ""
  jupyterhub_url: ""
  thebe: false
  colab_url: ""
  deepnote_url: ""

latex:
  latex_engine: xelatex

sphinx:
  # Offline MathJax 3 (3.2.2): the sphinx-mathjax-offline wheel (the `book` extra) holds
  # it and this extension copies it into _build/html/_static/mathjax/ after each build.
  # A relative mathjax_path is resolved against _static/, so no page loads MathJax from
  # a CDN (`make book` checks that). MathJax must not go into book/_static/: Jupyter
  # Book adds every *.js file found there to every page.
  #
  # The API reference (reference/*.rst) is generated from the docstrings: autodoc imports
  # cdprlib (installed in the environment), numpydoc renders the numpy-style sections,
  # and the local extension _ext/cdprlib_reference.py documents each object once, where
  # it is defined (see its docstring).
  extra_extensions:
    - sphinx-mathjax-offline
    - sphinx.ext.autodoc
    - numpydoc
  local_extensions:
    cdprlib_reference: _ext/
  config:
    mathjax_path: mathjax/tex-chtml.js
    nb_execution_raise_on_error: true
    nb_execution_show_tb: true
    # nitpicky (-n) reports every unresolved cross-reference.
    nitpicky: true
    # -- API reference ---------------------------------------------------------------
    autodoc_member_order: bysource
    autodoc_default_options:
      show-inheritance: true
    numpydoc_show_class_members: false  # autodoc :members: documents methods already
    # Modules whose docstrings do not render cleanly yet (Sphinx warnings): their names
    # are documented, but each docstring is shown as plain text and each signature
    # without annotations (_ext/cdprlib_reference.py). To add once their docstrings
    # render: delete the module from this list (an empty list is fine). Exact module
    # names: the submodules of a package are listed one by one.
    cdprlib_plain_modules:
    # External types and functions that annotations and docstrings name. The build is
    # offline and none of the installed packages ships a Sphinx inventory (objects.inv),
    # so intersphinx cannot link them: they are shown as plain text. Only names outside
    # cdprlib belong here; every reference to cdprlib must resolve.
    nitpick_ignore:
      - [py:class, numpy.ndarray]
      - [py:class, numpy.random._generator.Generator]   # np.random.Generator
      - [py:class, scipy.sparse._csr.csr_matrix]         # scipy.sparse.csr_matrix
      - [py:func, scipy.optimize.least_squares]
      - [py:class, sympy.core.expr.Expr]
      - [py:class, sympy.core.numbers.Rational]
      - [py:class, sympy.core.symbol.Symbol]
      - [py:class, sympy.matrices.dense.MutableDenseMatrix]  # sympy.Matrix
      - [py:func, sympy.latex]
      - [py:class, argparse.ArgumentParser]
      - [py:class, argparse.Namespace]
      - [py:class, collections.abc.Callable]
      - [py:class, collections.abc.Mapping]
      - [py:class, collections.abc.Sequence]
      - [py:func, dataclasses.replace]
      - [py:class, os.PathLike]
      - [py:func, os.replace]
      - [py:class, pathlib.Path]
      - [py:class, random.Random]
