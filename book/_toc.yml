# Table of contents: one MyST Markdown notebook per chapter, then the API reference.
# Reference: https://jupyterbook.org/en/stable/structure/toc.html
format: jb-book
root: intro
parts:
  - caption: Chapters
    chapters:
      - file: model
      - file: derivation
      - file: equilibria
      - file: acquisition
      - file: lambda_sweep
      - file: experiments
      - file: real_robot
      - file: irma2025
      - file: sensors
      - file: own_robot
      - file: uncertainty
      - file: identifiability
      - file: pulley_orientation
      - file: planning
      - file: convergence_basin
  # The API reference: generated from the docstrings (autodoc, numpydoc); see
  # reference/index.rst.
  - caption: Reference
    chapters:
      - file: reference/index
      - file: reference/model
      - file: reference/statics
      - file: reference/equilibria
      - file: reference/acquisition
      - file: reference/calibration
      - file: reference/design
      - file: reference/studies
      - file: reference/symbolic
      - file: reference/cli
