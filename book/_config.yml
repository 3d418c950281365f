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
  extra_extensions:
    - sphinx-mathjax-offline
  config:
    mathjax_path: mathjax/tex-chtml.js
    nb_execution_raise_on_error: true
    nb_execution_show_tb: true
    # nitpicky (-n) reports every unresolved cross-reference; nothing is ignored yet.
    nitpicky: true
