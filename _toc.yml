# Table of contents. Each results chapter is a notebook that papermill executes from notebooks/NAME.ipynb
# into book/_generated/NAME.ipynb (`make book`); a new chapter is one line, before the references.
format: jb-book
root: book/intro
chapters:
  - file: book/methods
  - file: book/_generated/01_packing
  - file: book/references
