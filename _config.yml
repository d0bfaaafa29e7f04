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

# The PDF: Sphinx's pdflatex builder (`make pdf`, part of `make book` when TeX is installed). jupyterbook-latex is
# off: its default pulls a 1.4 GB font package; Debian's latexmk texlive-latex-extra texlive-fonts-recommended
# tex-gyre (about 355 MB) suffice.
latex:
  latex_engine: pdflatex
  use_jupyterbook_latex: false
  latex_documents:
    targetname: quadrons.tex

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
    html_css_files:
      - quadrons.css
    mathjax_path: mathjax/tex-mml-chtml.js
    # Markdown a cell displays (the tables of quadrons.tables) is MyST, so that $...$ is mathematics there too.
    nb_render_markdown_format: myst
    # The PDF (pdflatex, Debian's texlive-latex-extra): text may carry Greek letters and a few symbols in
    # Unicode (figure labels, glued strings); pdflatex's inputenc needs each declared.
    latex_elements:
      preamble: |
        \DeclareUnicodeCharacter{03B1}{\ensuremath{\alpha}}
        \DeclareUnicodeCharacter{03B2}{\ensuremath{\beta}}
        \DeclareUnicodeCharacter{03B3}{\ensuremath{\gamma}}
        \DeclareUnicodeCharacter{03B4}{\ensuremath{\delta}}
        \DeclareUnicodeCharacter{03B5}{\ensuremath{\varepsilon}}
        \DeclareUnicodeCharacter{03B6}{\ensuremath{\zeta}}
        \DeclareUnicodeCharacter{03B7}{\ensuremath{\eta}}
        \DeclareUnicodeCharacter{03B8}{\ensuremath{\theta}}
        \DeclareUnicodeCharacter{03BA}{\ensuremath{\kappa}}
        \DeclareUnicodeCharacter{03BB}{\ensuremath{\lambda}}
        \DeclareUnicodeCharacter{03BC}{\ensuremath{\mu}}
        \DeclareUnicodeCharacter{03BD}{\ensuremath{\nu}}
        \DeclareUnicodeCharacter{03BE}{\ensuremath{\xi}}
        \DeclareUnicodeCharacter{03C0}{\ensuremath{\pi}}
        \DeclareUnicodeCharacter{03C1}{\ensuremath{\rho}}
        \DeclareUnicodeCharacter{03C3}{\ensuremath{\sigma}}
        \DeclareUnicodeCharacter{03C4}{\ensuremath{\tau}}
        \DeclareUnicodeCharacter{03C6}{\ensuremath{\varphi}}
        \DeclareUnicodeCharacter{03D5}{\ensuremath{\phi}}
        \DeclareUnicodeCharacter{03C7}{\ensuremath{\chi}}
        \DeclareUnicodeCharacter{03C8}{\ensuremath{\psi}}
        \DeclareUnicodeCharacter{03C9}{\ensuremath{\omega}}
        \DeclareUnicodeCharacter{0393}{\ensuremath{\Gamma}}
        \DeclareUnicodeCharacter{0394}{\ensuremath{\Delta}}
        \DeclareUnicodeCharacter{0398}{\ensuremath{\Theta}}
        \DeclareUnicodeCharacter{039B}{\ensuremath{\Lambda}}
        \DeclareUnicodeCharacter{03A3}{\ensuremath{\Sigma}}
        \DeclareUnicodeCharacter{03A6}{\ensuremath{\Phi}}
        \DeclareUnicodeCharacter{03A8}{\ensuremath{\Psi}}
        \DeclareUnicodeCharacter{03A9}{\ensuremath{\Omega}}
        \DeclareUnicodeCharacter{2032}{\ensuremath{'}}
        \DeclareUnicodeCharacter{2033}{\ensuremath{''}}
        \DeclareUnicodeCharacter{2264}{\ensuremath{\leq}}
        \DeclareUnicodeCharacter{2265}{\ensuremath{\geq}}
        \DeclareUnicodeCharacter{00D7}{\ensuremath{\times}}
        \DeclareUnicodeCharacter{2212}{\ensuremath{-}}
        \DeclareUnicodeCharacter{00B7}{\ensuremath{\cdot}}
        \DeclareUnicodeCharacter{00B1}{\ensuremath{\pm}}
        \DeclareUnicodeCharacter{2248}{\ensuremath{\approx}}
        \DeclareUnicodeCharacter{2260}{\ensuremath{\neq}}
        \DeclareUnicodeCharacter{2192}{\ensuremath{\rightarrow}}
        \DeclareUnicodeCharacter{2297}{\ensuremath{\otimes}}
        \DeclareUnicodeCharacter{2211}{\ensuremath{\sum}}
        \DeclareUnicodeCharacter{221A}{\ensuremath{\surd}}
        \DeclareUnicodeCharacter{221E}{\ensuremath{\infty}}
        \DeclareUnicodeCharacter{2208}{\ensuremath{\in}}
        \DeclareUnicodeCharacter{27E8}{\ensuremath{\langle}}
        \DeclareUnicodeCharacter{27E9}{\ensuremath{\rangle}}
        \DeclareUnicodeCharacter{2207}{\ensuremath{\nabla}}
        \DeclareUnicodeCharacter{2202}{\ensuremath{\partial}}
        \DeclareUnicodeCharacter{2261}{\ensuremath{\equiv}}
        \DeclareUnicodeCharacter{22C5}{\ensuremath{\cdot}}
        \DeclareUnicodeCharacter{2243}{\ensuremath{\simeq}}
        \DeclareUnicodeCharacter{221D}{\ensuremath{\propto}}
        \DeclareUnicodeCharacter{0304}{\ensuremath{^{-}}}
