# quadrons: the three commands of the project.
#
#   make test               the fast test suite (pytest -m "not slow"), book build at the smoke preset included
#   make test-portable      the DEM, tessellation, free cell and golden tests with numba compiling for a generic x86-64
#   make test-all           every test, slow ones too
#   make book [PRESET=P]    execute the stale notebooks/*.ipynb with papermill at preset P (default: default)
#                           into book/_generated/, then build the HTML (_build/html/) and, with TeX, the PDF
#   make bench [BENCH_ARGS=...]   DEM throughput benchmark (benchmarks/dem_throughput.py)
#
# Each target first bootstraps .venv from environment.lock (hash-checked) when .venv is missing or the lock
# has changed since it was installed, and unpacks a pinned MathJax for the book (npm registry, hash-checked).
# To start the environment from scratch: `make clean-venv test`.

SHELL := /bin/bash
.SHELLFLAGS := -eu -o pipefail -c
.DEFAULT_GOAL := help

PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
VENV_STAMP := $(VENV)/.installed-from-lock

PRESET ?= default
NOTEBOOKS := $(sort $(wildcard notebooks/*.ipynb))
GENERATED_DIR := book/_generated
JB_FLAGS := -W -n --keep-going

# MathJax is served from the built book (an offline reader would otherwise see raw TeX). The npm tarball is
# pinned by version and sha256; only the bundle Sphinx loads (tex-mml-chtml.js), its fonts and the
# components it loads on demand are unpacked into book/_static/mathjax/ (ignored by git).
MATHJAX_VERSION := 3.2.2
MATHJAX_SHA256 := 1b9c0a1c44df864e915690558e72adb9cc5203360daefd385084ced3b6c64c09
MATHJAX_DIR := book/_static/mathjax
MATHJAX_STAMP := $(MATHJAX_DIR)/.mathjax-$(MATHJAX_VERSION)
MATHJAX_PARTS := tex-mml-chtml.js input output/chtml a11y ui sre adaptors

BENCH_ARGS ?=

.PHONY: help venv mathjax test test-portable test-all book html pdf bench clean clean-venv

# Reproducible builds: every timestamp the build writes (Sphinx, pdfTeX) is the last commit's time.
SOURCE_DATE_EPOCH ?= $(shell git log -1 --format=%ct 2>/dev/null || echo 0)
export SOURCE_DATE_EPOCH
export FORCE_SOURCE_DATE := 1

help:
	@sed -n '3,9p' Makefile | sed 's/^# \{0,1\}//'

venv: $(VENV_STAMP)

# The stamp is newer than the lock once the lock's exact pins are installed; a changed lock reinstalls.
# The lock pins setuptools and wheel too, so the package is built with those (no build isolation, no
# unpinned download).
$(VENV_STAMP): environment.lock pyproject.toml
	@if [ ! -x $(PY) ]; then echo "Creating $(VENV) from environment.lock"; $(PYTHON) -m venv $(VENV); fi
	$(PY) -m pip install --require-hashes -r environment.lock
	$(PY) -m pip install --no-deps --no-build-isolation -e .
	@touch $@

mathjax: $(MATHJAX_STAMP)

$(MATHJAX_STAMP):
	@command -v npm >/dev/null || { echo "npm is needed once to fetch MathJax (Debian: apt-get install npm)"; exit 1; }
	@rm -rf $(MATHJAX_DIR) && mkdir -p $(MATHJAX_DIR)
	@tmp=$$(mktemp -d) && trap 'rm -rf "$$tmp"' EXIT && \
	  (cd "$$tmp" && npm pack --silent mathjax@$(MATHJAX_VERSION) >/dev/null) && \
	  echo "$(MATHJAX_SHA256)  $$tmp/mathjax-$(MATHJAX_VERSION).tgz" | sha256sum --check --quiet && \
	  tar -xzf "$$tmp/mathjax-$(MATHJAX_VERSION).tgz" -C "$$tmp" && \
	  cp "$$tmp/package/LICENSE" $(MATHJAX_DIR)/ && \
	  for part in $(MATHJAX_PARTS); do \
	    mkdir -p "$(MATHJAX_DIR)/$$(dirname $$part)" && cp -R "$$tmp/package/es5/$$part" "$(MATHJAX_DIR)/$$part"; \
	  done
	@touch $@
	@echo "MathJax $(MATHJAX_VERSION) unpacked into $(MATHJAX_DIR)"

test: $(VENV_STAMP) $(MATHJAX_STAMP)
	$(PY) -m pytest -m "not slow" --durations=15

# The same numerics compiled for a generic x86-64 (no AVX, no FMA): the bits differ from the host's, the tests must
# not (their bounds come from the methods; tests/test_golden.py's from the growth of a 1-ulp difference). numba
# keys its on-disk cache by CPU name and features, so these kernels sit beside the host's and neither is served
# to the other (tests/test_dem_kernel_cache.py).
# numpy's own SIMD paths (exp, sums) are switched off too (NPY_DISABLE_CPU_FEATURES: every dispatched feature this
# CPU has), as on a CPU without them: the radii and the grown initial states must keep their bits
# (quadrons.sizes.portable_exp).
PORTABLE_TESTS := $(sort $(wildcard tests/test_dem_*.py)) tests/test_tessellation.py tests/test_network.py \
                  tests/test_freecell.py tests/test_golden.py tests/test_sizes.py
NUMPY_DISPATCHED = $(shell $(PY) -c "import numpy._core._multiarray_umath as m; print(' '.join(f for f in m.__cpu_dispatch__ if m.__cpu_features__.get(f)))")
test-portable: $(VENV_STAMP)
	NUMBA_CPU_NAME=generic NPY_DISABLE_CPU_FEATURES="$(NUMPY_DISPATCHED)" $(PY) -m pytest -m "not slow" $(PORTABLE_TESTS)

test-all: $(VENV_STAMP) $(MATHJAX_STAMP)
	$(PY) -m pytest

# Notebooks run from the repository root, so relative paths (data/cache/) mean the same as on the CLI.
# quadrons.book re-executes a notebook only when it changed, the library or the lock changed, or it ran at
# another preset (a stamp beside each executed copy); papermill writes a hidden partial file, renamed on success.
book: $(VENV_STAMP) $(MATHJAX_STAMP)
	$(PY) -m quadrons.book --preset $(PRESET)
	$(MAKE) html
	$(MAKE) pdf

# The PDF through Sphinx's pdflatex builder, with no code (quadrons.book.pdf_config: _config.yml plus
# nb_remove_code_source and the commit and date for the title page); without TeX the HTML is still built and this
# says how to get TeX. _build/latex/ is made afresh each time: LaTeX's auxiliary files of another document class
# (a build before the howto class) break the next run, and the whole run takes well under a minute.
TEX_PACKAGES := latexmk texlive-latex-extra texlive-fonts-recommended tex-gyre
pdf: $(VENV_STAMP)
	@if command -v latexmk >/dev/null && command -v pdflatex >/dev/null; then \
	  $(PY) -m quadrons.book --pdf-config _build/_config_pdf.yml >/dev/null && rm -rf _build/latex && \
	  $(VENV)/bin/jupyter-book build . --builder pdflatex --config _build/_config_pdf.yml $(JB_FLAGS) && \
	  echo "PDF: _build/latex/quadrons.pdf"; \
	else \
	  echo "PDF skipped: TeX is not installed (Debian: sudo apt-get install $(TEX_PACKAGES))"; \
	fi

# Build the HTML from the executed notebooks already in book/_generated/ (no execution).
html: $(VENV_STAMP) $(MATHJAX_STAMP)
	$(PY) -m quadrons.provenance reproduction
	$(VENV)/bin/jupyter-book build . $(JB_FLAGS)
	$(PY) -m quadrons.provenance manifest --out book/_build/manifest.json
	@echo "Book: _build/html/index.html; figure manifest: book/_build/manifest.json"

bench: $(VENV_STAMP)
	$(PY) benchmarks/dem_throughput.py $(BENCH_ARGS)

clean:
	rm -rf _build $(GENERATED_DIR)

clean-venv:
	rm -rf $(VENV)
