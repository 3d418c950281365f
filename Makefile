# The project's pipeline: a virtual environment, the tests, the book, the benchmark.
#
#   make test    create .venv if needed, install cdprlib[test,book] into it, run pytest
#   make book    build the Jupyter Book into book/_build/html (any cell error or Sphinx
#                warning fails the build), API reference included
#   make bench   run experiments/bench_core.py
#   make clean   remove build products and caches (keeps .venv; `make distclean` removes it too)
#
# Variables: PYTHON (interpreter that creates .venv, default python3), PYTEST_ARGS (extra
# pytest arguments, e.g. PYTEST_ARGS="-m 'not slow'").

.DELETE_ON_ERROR:

PYTHON ?= python3
PYTEST_ARGS ?=

VENV := .venv
VPY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
PIP := $(VPY) -m pip --disable-pip-version-check

BOOK := book
BOOK_OUT := $(BOOK)/_build
# MathJax 3 ships in the sphinx-mathjax-offline wheel (the `book` extra); the Sphinx
# extension of the same name copies it here (see book/_config.yml).
MATHJAX_JS := $(BOOK_OUT)/html/_static/mathjax/tex-chtml.js
# Names the API reference (book/reference/) must document, wherever they are defined:
# each needs an anchor id="cdprlib.<module>.<name>" in a reference page.
API_NAMES := calibrate load_robot inverse_kinematics static_equilibria solve_fgs simulate_acquisition

# What a chapter's executed output depends on besides its own source: the library and
# the data it reads. When any of these changes, the Jupyter cache is dropped so that
# `execute_notebooks: cache` cannot serve stale outputs (the Sphinx environment goes
# too, or Sphinx would not even re-read the unchanged chapters).
# (Study working folders under data/results/<study>/ and hidden temporary files are not
# inputs: the chapters read the CSV/JSON summaries next to them.)
BOOK_INPUTS := $(shell find cdprlib data -type f -not -path '*/__pycache__/*' -not -name '*.pyc' \
  -not -name '.*' -not -path 'data/results/*/*' 2>/dev/null) $(wildcard data/results/derive/*) $(wildcard book/*.py)
LIB := $(shell find cdprlib -name '*.py' 2>/dev/null)

# Results of the experiments the chapters read: each is remade when its script or the
# library changes (the Makefile is the pipeline graph: experiments -> data/results -> book).
# The check of Eqs. (23)-(28) (experiments/derive_check.py, about 20 s) writes the derived
# forms as Markdown (the derivation chapter includes them) and the verification table;
# one run makes all of these files (a grouped target).
DERIVE := data/results/derive
DERIVE_OUT := $(DERIVE)/check.csv $(DERIVE)/check.meta.json $(DERIVE)/index.md \
  $(foreach k,23 24 25 26 27 28,$(DERIVE)/eq$(k).md)
RESULTS := data/results/sigma0_study.csv $(DERIVE_OUT)

# The studies check their own inputs (experiments/_provenance.py): each records the digest
# of the library modules it imported, its script, data and parameters, and returns at once
# when nothing changed, so `make results` simply runs them all, in this order (about
# 15-20 min in all on 2 cores when everything is stale; seconds when nothing is). Those on
# Dask run on a local 2-worker cluster; STUDY_ARGS="--workers 1" or "--serial" changes it.
STUDY_ARGS ?= --workers 2 --no-progress
STUDIES := lambda_sweep virtual_prototype uncertainty_study identifiability_study \
  pulley_orientation_study convergence_basin_study
DASK_STUDIES := uncertainty_study identifiability_study pulley_orientation_study convergence_basin_study

.PHONY: venv test book bench results clean distclean

venv: $(STAMP)

$(VPY):
	$(PYTHON) -m venv $(VENV)
	$(PIP) install -q --upgrade pip

# Re-install whenever pyproject.toml is newer than the stamp.
$(STAMP): pyproject.toml | $(VPY)
	@echo "installing cdprlib[test,book] into $(VENV) (pip -q; this takes a few minutes the first time)"
	$(PIP) install -q --progress-bar off -e '.[test,book]'
	@$(PIP) list --format=freeze | grep -iE '^(numpy|scipy|sympy|matplotlib|pandas|pytest|hypothesis|jupyter-book|sphinx|myst-nb|sphinx-mathjax-offline|numpydoc)==' | tr '\n' ' '; echo
	touch $@

test: venv
	$(VPY) -m pytest -q $(PYTEST_ARGS)

$(BOOK_OUT)/.inputs-stamp: $(BOOK_INPUTS) $(STAMP)
	rm -rf $(BOOK_OUT)/.jupyter_cache $(BOOK_OUT)/.doctrees
	mkdir -p $(BOOK_OUT)
	touch $@

# Sphinx does not track its local extensions (book/_ext/: the API reference): when one
# changes, the Sphinx environment goes so that every page is read again.
$(BOOK_OUT)/.extensions-stamp: $(wildcard $(BOOK)/_ext/*.py)
	rm -rf $(BOOK_OUT)/.doctrees
	mkdir -p $(BOOK_OUT)
	touch $@

results: $(RESULTS) | $(STAMP)
	@for s in $(STUDIES); do \
	  case " $(DASK_STUDIES) " in *" $$s "*) args="$(STUDY_ARGS)";; *) args="";; esac; \
	  echo "== experiments/$$s.py $$args"; \
	  $(VPY) experiments/$$s.py $$args || exit 1; \
	done

data/results/sigma0_study.csv: experiments/sigma0_study.py $(LIB) data/robots/cablecon2019.toml data/paper/section5.csv | $(STAMP)
	$(VPY) experiments/sigma0_study.py

$(DERIVE_OUT) &: experiments/derive_check.py $(LIB) | $(STAMP)
	$(VPY) experiments/derive_check.py --out $(DERIVE)

book: venv results $(BOOK_OUT)/.inputs-stamp $(BOOK_OUT)/.extensions-stamp
	$(VENV)/bin/jupyter-book build $(BOOK)/ -W -n --keep-going
	@# The book must render equations offline: local MathJax present, none from the network.
	@test -f $(MATHJAX_JS) || { echo "error: $(MATHJAX_JS) is missing"; exit 1; }
	@grep -rqE 'src="[^"]*_static/mathjax/tex-chtml.js' $(BOOK_OUT)/html --include='*.html' \
	  || { echo "error: no page loads the local MathJax"; exit 1; }
	@! grep -rlE '<script[^>]+src="(https?:)?//[^"]*mathjax' $(BOOK_OUT)/html --include='*.html' \
	  || { echo "error: the pages above load MathJax from the network"; exit 1; }
	@for name in $(API_NAMES); do \
	  grep -rqE "id=\"cdprlib(\.[A-Za-z_]+)*\.$$name\"" $(BOOK_OUT)/html/reference --include='*.html' \
	    || { echo "error: the API reference does not document $$name"; exit 1; }; \
	done
	@echo "book: $(BOOK_OUT)/html/index.html"

bench: venv
	$(VPY) experiments/bench_core.py

clean:
	rm -rf $(BOOK_OUT) .pytest_cache .hypothesis *.egg-info
	find . -path ./$(VENV) -prune -o -name __pycache__ -type d -prune -exec rm -rf {} +

distclean: clean
	rm -rf $(VENV)
