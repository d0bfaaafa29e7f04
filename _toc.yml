# Table of contents. Each results chapter is a notebook that papermill executes from notebooks/NAME.ipynb
# into book/_generated/NAME.ipynb (`make book`); a new chapter is one line, before the references.
format: jb-book
root: book/intro
chapters:
  - file: book/methods
  - file: book/theory
  - file: book/_generated/01_packing
  - file: book/_generated/02_phi_prime
  - file: book/_generated/03_cell_order
  - file: book/_generated/04_conditional_pdfs
  - file: book/_generated/05_free_cell_model
  - file: book/_generated/06_uniform_measure
  - file: book/_generated/08_paper_scale
  - file: book/conclusions
  - file: book/comparison
  - file: book/_generated/07_verdicts
  - file: book/reproducing
  - file: book/references
