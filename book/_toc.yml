# Table of contents: one MyST Markdown notebook per chapter.
# Reference: https://jupyterbook.org/en/stable/structure/toc.html
format: jb-book
root: intro
chapters:
  - file: model
  - file: derivation
  - file: equilibria
  - file: acquisition
  - file: lambda_sweep
  - file: experiments
  - file: own_robot
  - file: uncertainty
  - file: identifiability
  - file: pulley_orientation
  - file: convergence_basin
