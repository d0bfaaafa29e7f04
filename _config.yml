# Jupyter Book 1.x configuration (top level of the repository; `jupyter-book build .`).
# Jupyter Book 2.x is not used: it downloads its theme and templates at build time and cannot build offline.
title: "Planar granular assemblies, regenerated"
author: "The quadrons project"
copyright: "2025"
logo: ""

# Sphinx sees only the files the table of contents names; everything else in the repository
# (sources, tests, the unexecuted notebooks, the virtual environment) is excluded twice over.
only_build_toc_files: true
exclude_patterns:
  - _build
  - .venv
  - .git
  - .ci
  - .pytest_cache
  - .hypothesis
  - "**.ipynb_checkpoints"
  - notebooks
  - src
  - tests
  - benchmarks
  - data
  - book/_static
  - README.md

# papermill executes notebooks/*.ipynb into book/_generated/ first (`make book`); the book never executes.
execute:
  execute_notebooks: "off"

parse:
  myst_enable_extensions:
    - amsmath
    - colon_fence
    - dollarmath
    - substitution

# Citations: sphinxcontrib-bibtex, from the paper's own bibliography.
bibtex_bibfiles:
  - book/references.bib

html:
  use_repository_button: false
  use_issues_button: false
  use_edit_page_button: false
  home_page_in_navbar: true

latex:
  use_jupyterbook_latex: false

sphinx:
  local_extensions:
    # Must load before sphinxcontrib.bibtex formats the bibliography: registers the pybtex style "paper".
    paper_bibstyle: book/_ext
  config:
    bibtex_reference_style: author_year
    bibtex_default_style: paper
    # MathJax is served from the built site, never from a CDN: `make mathjax` unpacks MathJax
    # (npm package mathjax, pinned with its hash in the Makefile) into book/_static/mathjax/, which
    # Sphinx copies to _build/html/_static/mathjax/. A relative mathjax_path is relative to _static.
    # Note: do not create a top-level `_static/` folder: Jupyter Book would then inject every .js file
    # of the static paths (all of MathJax's components) into every page.
    html_static_path:
      - book/_static
    mathjax_path: mathjax/tex-mml-chtml.js
