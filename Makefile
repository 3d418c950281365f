# The project's pipeline: a virtual environment, the tests, the results, the book.
#
#   make test     create .venv if needed, install cdprlib[test,book] into it with the
#                 versions of the lock (constraints.txt), run pytest
#   make lock     refresh the lock constraints.txt (see below)
#   make results  make every results file the book reads that is out of date (see below),
#                 and the converted real data (data/real/)
#   make book     the results, then the Jupyter Book into book/_build/html (any cell error
#                 or Sphinx warning fails the build; the API reference is part of it);
#                 `make -n book` shows what would run
#   make bench    run experiments/bench_core.py; `make bench-calibration` runs
#                 experiments/bench_calibration.py --routes, `make bench-guess`
#                 experiments/bench_guess.py (measurements, see below), `make
#                 bench-symbolic` experiments/bench_symbolic.py (the full check of
#                 Eqs. 23-28, median of 3 fresh processes; prints, writes nothing), `make
#                 bench-startup` experiments/bench_startup.py --write (the `cdpr`
#                 command's startup as whole processes, see below), `make bench-search`
#                 experiments/bench_search_random.py (the tension-free search on random
#                 robots at lambda = 60; a few minutes), `make bench-plan`
#                 experiments/bench_plan.py --write (the planner's next set-point after
#                 60 measured sets, in process and as a whole `cdpr plan` process), `make
#                 bench-irma2025 IRMA4U_DATA=FOLDER` experiments/bench_irma2025.py (the lab's
#                 2025 runs: reading + detection, the 27-set calibration; the files are not
#                 distributed)
#   make clean    remove build products and caches (keeps .venv; `make distclean` removes it too)
#
# Variables: PYTHON (interpreter that creates .venv and runs experiments/deps.py, default
# python3), PYTEST_ARGS (extra pytest arguments, e.g. PYTEST_ARGS="-m 'not slow'"),
# STUDY_ARGS (Dask options of the studies that run on Dask, default "--workers 2
# --no-progress"; "--workers 1" or "--serial" change it).

.DELETE_ON_ERROR:
# One recipe at a time: the studies use both cores themselves (Dask workers), and make's
# own parallelism would only oversubscribe them.
.NOTPARALLEL:
MAKEFLAGS += --no-builtin-rules
.SUFFIXES:

PYTHON ?= python3
PYTEST_ARGS ?=
STUDY_ARGS ?= --workers 2 --no-progress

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

.PHONY: venv lock test results book bench bench-calibration bench-guess bench-symbolic bench-startup bench-search bench-plan irma2025 bench-irma2025 clean distclean FORCE
.DEFAULT_GOAL := venv

# --- the graph: experiments -> data/results -> book --------------------------------------
#
# Each results file that the book reads is a target. Its prerequisites are the script that
# writes it, every project module the script imports, transitively (cdprlib and the
# helpers in experiments/), and the data files it reads. The module lists are computed
# from the sources by experiments/deps.py (ast, no import) into experiments/deps.mk
# (generated, not committed: DEPS_<script>), which make remakes before anything else when
# a source file changes or one is added, moved or removed. So a change of cdprlib/fgs.py
# reruns exactly the scripts that import it, directly or not.
#
# Each script also checks its own inputs (experiments/_provenance.py: a digest of the same
# files, its data and parameters, recorded in its meta file) and returns at once, writing
# nothing, when they are unchanged; the recipe then touches the outputs so that make sees
# them up to date. This matters after a fresh clone, where file times mean nothing: every
# script is run once, finds its digest fresh, and the committed results stay as they are.
# A real rerun of everything takes 15-20 min on 2 cores; seconds when nothing changed.

DEPS_MK := experiments/deps.mk
DEPS_SOURCES := $(sort $(wildcard experiments/*.py) \
  $(shell find cdprlib -name '*.py' -not -path '*/__pycache__/*' 2>/dev/null))
ifneq ($(filter-out clean distclean,$(or $(MAKECMDGOALS),venv)),)
include $(DEPS_MK)
endif
# Remade when a source is newer than it, or when the set of sources is not the one it was
# computed from (DEPS_SOURCES_SEEN, recorded in it): a module added or removed.
DEPS_SET_CHANGED := $(strip $(filter-out $(DEPS_SOURCES_SEEN),$(DEPS_SOURCES)) \
  $(filter-out $(DEPS_SOURCES),$(DEPS_SOURCES_SEEN)))
$(DEPS_MK): experiments/deps.py $(DEPS_SOURCES) $(if $(DEPS_SET_CHANGED),FORCE)
	$(PYTHON) experiments/deps.py --out $@

R := data/results
ROBOT := data/robots/cablecon2019.toml
ROBOT_PRINTED := data/robots/cablecon2019_as_printed.toml
PAPER := data/paper/section5.csv
TABLE2 := data/paper/table2.csv
EXAMPLE := data/robots/example_4cables.toml

# $(call result,SCRIPT,OUTPUTS,DATA,ARGS): the OUTPUTS (file names under data/results/) are
# written by one run of `experiments/SCRIPT.py ARGS` (a grouped target); prerequisites: the
# script and its imports (DEPS_SCRIPT) and DATA.
RESULTS :=
define result
RESULTS += $(addprefix $(R)/,$(2))
$(addprefix $(R)/,$(2)) &: $$(DEPS_$(1)) $(3) | $$(STAMP)
	$$(VPY) experiments/$(1).py $(4)
	@touch $(addprefix $(R)/,$(2))
endef

$(eval $(call result,sigma0_study,sigma0_study.csv sigma0_study.json sigma0_study.meta.json,\
  $(ROBOT) $(ROBOT_PRINTED) $(PAPER)))
# the check of Eqs. (23)-(28) and of the pulley torque model (about 30 s): the derived forms
# as Markdown (the derivation chapter includes them) and the verification table
$(eval $(call result,derive_check,$(addprefix derive/,check.csv check.meta.json index.md torque.md \
  $(foreach k,23 24 25 26 27 28,eq$(k).md)),,--out $(R)/derive))
$(eval $(call result,lambda_sweep,lambda_sweep.csv lambda_sweep.meta.json,$(ROBOT) $(PAPER)))
$(eval $(call result,virtual_prototype,virtual_prototype_runs.csv virtual_prototype_sources.csv \
  virtual_prototype_orientation_sweep.csv virtual_prototype.meta.json,$(ROBOT)))
# on Dask: STUDY_ARGS
$(eval $(call result,uncertainty_study,uncertainty_mc.csv uncertainty_pred.csv \
  uncertainty_study.meta.json,$(ROBOT) $(PAPER),$(STUDY_ARGS)))
$(eval $(call result,identifiability_study,identifiability.csv identifiability.json \
  identifiability.meta.json,$(ROBOT),$(STUDY_ARGS)))
$(eval $(call result,pulley_orientation_study,pulley_orientation.csv pulley_orientation.json \
  pulley_orientation.meta.json,$(ROBOT),$(STUDY_ARGS)))
$(eval $(call result,convergence_basin_study,convergence_basin.csv convergence_basin.meta.json,\
  $(ROBOT),$(STUDY_ARGS)))
# the tension-free search (calibrate(guess="search")): recovery of the truth over 100 seeds
# on the paper robot and the 4-cable example (about 2-3 min)
$(eval $(call result,search_recovery,search_recovery.csv search_recovery.meta.json,\
  $(ROBOT) $(EXAMPLE)))
# SIMULATED: the tension-free search on 320 random robots (hypothesis; n = 2..5, pulleys on
# polygons and rectangles, every kind of swivel axis), ideal and noisy logs (about 25 min)
$(eval $(call result,search_random_robots,search_random_robots.csv search_random_robots.meta.json,))
# SIMULATED: the consistency test and the outliers on clean logs at the noise they are tested
# against, 200 seeds, both robots, every sensor set, unweighted and weighted fits (a few minutes)
$(eval $(call result,consistency_calibration,consistency_calibration.csv consistency_calibration.meta.json,\
  $(ROBOT) $(EXAMPLE)))
# SIMULATED: a labelled corpus of clean and corrupted logs, and the exit status of each
# (experiments/trust_corpus.py; the book's section "When to trust an answer").
$(eval $(call result,trust_corpus,trust_corpus.csv trust_corpus.meta.json,$(ROBOT) $(EXAMPLE) $(ROBOT_PRINTED)))
# the equilibria of Sec. 5.1 that the book shows (a few seconds): all of them for T0, T0,pert and
# T0,pert as printed (Table 1 corrected) and for T0 (Table 1 as printed), the stable one along a
# scan of T0,pert's first component, and those for the Eq. (12) tensions at Table 2's start poses
$(eval $(call result,start_equilibria,start_equilibria.json start_equilibria.meta.json,\
  $(ROBOT) $(ROBOT_PRINTED) $(PAPER) $(TABLE2)))
# the acquisition of Sec. 4 for lambda = 60 from that start pose (the reproduction summary)
$(eval $(call result,acquisition_path,acquisition_path.json acquisition_path.meta.json,\
  $(ROBOT) $(PAPER) $(R)/start_equilibria.json))
# SIMULATED: the 4-cable example's ideal log calibrated from a wrong guess (the own-robot chapter)
$(eval $(call result,own_robot_example,own_robot_example.json own_robot_example.meta.json,$(EXAMPLE)))
# SIMULATED: the bias of p0 at a large noise on the lengths and whether p0_std (std and the
# predicted bias in quadrature) covers the error, lam = 60 and 240 (about 1.5 min)
$(eval $(call result,bias_study,bias_study.csv bias_study.meta.json,$(ROBOT) $(PAPER)))

# Real data converted into the project's formats: the IRMA lab's files of a homing run of
# the GRAB prototype (data/real/grab33_2019/, GPL-3.0: see the README there) made into a
# robot file and a measurement log by the two import commands, committed so that the book
# can read them. Prerequisites: the raw files and the modules that convert them (the
# readers of cdprlib/io/irma/, the writers of robot.py, robotfile.py, io/logs.py and
# io/files.py, the command). The conversion is deterministic: tests/test_irma.py checks it
# gives the committed files.
REAL := data/real/grab33_2019
IMPORT_MODULES := $(sort $(wildcard cdprlib/io/irma/*.py) $(wildcard cdprlib/cli/*.py)) cdprlib/io/__init__.py \
  cdprlib/io/logs.py cdprlib/io/files.py cdprlib/robot.py cdprlib/robotfile.py cdprlib/__main__.py
CONVERTED := $(REAL)/grab33.toml $(REAL)/grab33_log.csv
$(REAL)/grab33.toml: $(REAL)/Grab_prototype_33.json $(IMPORT_MODULES) | $(STAMP)
	$(VPY) -m cdprlib import-robot --format irma-json $< --out $@
$(REAL)/grab33_log.csv: $(REAL)/data.log $(REAL)/grab33.toml $(REAL)/Grab_prototype_33.json $(IMPORT_MODULES) | $(STAMP)
	$(VPY) -m cdprlib import-log --format irma-log $< --robot $(REAL)/grab33.toml \
	  --config $(REAL)/Grab_prototype_33.json --out $@
# the 2019 run calibrated under every combination of the choices, its residuals and its
# leave-one-out fits (about a minute): the real-robot chapter
$(eval $(call result,real_robot_study,real_robot_variants.csv real_robot_residuals.csv real_robot_loo.csv \
  real_robot.json real_robot.meta.json,$(CONVERTED) $(REAL)/data.log $(REAL)/Grab_prototype_33.json \
  $(REAL)/results.json))
# what other sensors and estimated parameter groups buy: identifiability, a SIMULATED
# prototype, the real 2019 run (about a minute)
$(eval $(call result,sensors_study,sensors_identifiability.csv sensors_virtual_prototype.csv \
  sensors_real_robot.csv sensors_study.meta.json,$(ROBOT) $(PAPER) $(REAL)/grab33.toml $(REAL)/grab33_log.csv))

# SIMULATED: the acquisition planned against a p0 target (cdprlib.planning) beside the schedule of
# Sec. 4, each checked by 200 noisy simulations, on the paper robot, the 4-cable example and the
# GRAB geometry; the sequential mode, the criteria, a parameter group, and random robots of
# 2 to 5 cables (about 30 min)
$(eval $(call result,planning_study,planning_study.csv planning_study.json planning_study.meta.json,\
  $(ROBOT) $(EXAMPLE) $(REAL)/grab33.toml))

# Measurements, not derived results: the timings of experiments/bench_calibration.py (the
# lambda-sweep chapter shows them as "another moment, on a less loaded machine"). They
# describe the machine at one moment as much as the code, so a code change does not
# remake them: they are made when missing, and measured again on purpose with
# `make bench-calibration` (on a quiet machine).
MEASURED := $(R)/bench_calibration.csv $(R)/bench_calibration_routes.csv $(R)/bench_calibration.meta.json
$(MEASURED) &: | $(STAMP)
	$(VPY) experiments/bench_calibration.py --routes
# The same kind of measurement for the guesses (Eq. 29 sequential and batched, the solve,
# the search): made when missing, measured again with `make bench-guess` (a few minutes:
# the sequential continuation at lambda = 10,002 alone takes about 10 s a run).
MEASURED_GUESS := $(R)/bench_guess.csv $(R)/bench_guess.meta.json
$(MEASURED_GUESS) &: | $(STAMP)
	$(VPY) experiments/bench_guess.py
# And for the startup of the `cdpr` command (whole processes: `cdpr --help`, `cdpr calibrate`
# of a simulated lambda = 60 log, `import cdprlib`; about a minute): made when missing,
# measured again with `make bench-startup`.
MEASURED_STARTUP := $(R)/bench_startup.csv $(R)/bench_startup.meta.json
$(MEASURED_STARTUP) &: | $(STAMP)
	$(VPY) experiments/bench_startup.py --write

# And for the planner's sequential mode (the next set-point after 60 measured sets, as a library
# call and as a whole `cdpr plan --log` process; about half a minute): made when missing,
# measured again with `make bench-plan`.
MEASURED_PLAN := $(R)/bench_plan.json $(R)/bench_plan.meta.json
$(MEASURED_PLAN) &: | $(STAMP)
	$(VPY) experiments/bench_plan.py --write

# Tracked files: never deleted by make, even when their recipe fails or is interrupted
# (the scripts write atomically; derive_check.py writes its files on failure on purpose).
.PRECIOUS: $(RESULTS) $(MEASURED) $(MEASURED_GUESS) $(MEASURED_STARTUP) $(MEASURED_PLAN) $(CONVERTED)

results: $(RESULTS) $(CONVERTED)

# --- the virtual environment ---------------------------------------------------------------
#
# constraints.txt is the lock: the exact version of every package that the tests and the
# book were last run with (a `pip freeze`), passed to every pip install here, so that
# every machine gets the same versions. `make lock` refreshes it: a fresh temporary venv,
# an install of cdprlib[test,book] *without* the lock (the newest versions that
# pyproject.toml allows), its freeze written to constraints.txt. Commit it with the
# results of the tests and the book run on it; environment.yml pins the direct
# dependencies to the same versions (tests/test_environment.py checks both).
# When the lock changes, .venv is made anew (pip would not remove what the lock dropped).

LOCK := constraints.txt

venv: $(STAMP)

$(VENV)/pyvenv.cfg: $(LOCK)
	rm -rf $(VENV)
	$(PYTHON) -m venv $(VENV)
	$(PIP) install -q -c $(LOCK) --upgrade pip

# Re-install whenever pyproject.toml or the lock is newer than the stamp.
$(STAMP): pyproject.toml $(LOCK) | $(VENV)/pyvenv.cfg
	@echo "installing cdprlib[test,book] into $(VENV) with the versions of $(LOCK) (pip -q; a few minutes the first time)"
	$(PIP) install -q --progress-bar off -c $(LOCK) -e '.[test,book]'
	@$(PIP) list --format=freeze | grep -iE '^(numpy|scipy|sympy|matplotlib|pandas|pytest|hypothesis|jupyter-book|sphinx|myst-nb|sphinx-mathjax-offline|numpydoc)==' | tr '\n' ' '; echo
	touch $@

lock:
	@set -e; tmp=$$(mktemp -d); trap 'rm -rf "$$tmp"' EXIT; \
	echo "make lock: installing cdprlib[test,book] unconstrained into a temporary venv"; \
	$(PYTHON) -m venv "$$tmp/venv"; py="$$tmp/venv/bin/python"; \
	"$$py" -m pip install -q --disable-pip-version-check --upgrade pip; \
	"$$py" -m pip install -q --disable-pip-version-check --progress-bar off -e '.[test,book]'; \
	{ echo "# The lock: the exact versions that the tests and the book were last run with."; \
	  echo "# Made by \`make lock\`: a fresh virtual environment, \`pip install -e '.[test,book]'\`"; \
	  echo "# without this file, then \`pip freeze --exclude-editable\` (plus the pip that did it)."; \
	  echo "# \`make venv\` installs with \`pip install -c constraints.txt -e '.[test,book]'\`."; \
	  echo "# Refresh: \`make lock\`, then \`make test book\`, and pin environment.yml's direct"; \
	  echo "# dependencies to the new versions (tests/test_environment.py checks that)."; \
	  echo "# Made on: python $$("$$py" -c 'import platform; print(platform.python_version())')," \
	       "$$(uname -s) $$(uname -m)"; \
	  "$$py" -m pip --disable-pip-version-check --version | sed -E 's/^pip ([^ ]+).*/pip==\1/'; \
	  "$$py" -m pip --disable-pip-version-check freeze --exclude-editable; } > "$$tmp/lock"; \
	mv "$$tmp/lock" $(LOCK); \
	echo "make lock: wrote $(LOCK) ($$(grep -c '==' $(LOCK)) pins)"

test: venv
	$(VPY) -m pytest -q $(PYTEST_ARGS)

# --- the book --------------------------------------------------------------------------------

# What a chapter's executed output depends on besides its own source: the library, the
# data and results it reads, and what the lambda-sweep chapter imports to check that
# chapter's results are fresh (experiments/_provenance.py and the sweep's inputs). When
# any of these changes, the Jupyter cache is dropped so that `execute_notebooks: cache`
# cannot serve stale outputs (the Sphinx environment goes too, or Sphinx would not even
# re-read the unchanged chapters). Study working folders under data/results/<study>/ and
# hidden temporary files are not inputs: the chapters read the summaries next to them.
BOOK_INPUTS := $(sort $(shell find cdprlib data -type f -not -path '*/__pycache__/*' -not -name '*.pyc' \
  -not -name '.*' -not -path 'data/results/*/*' 2>/dev/null) $(wildcard $(R)/derive/*) \
  $(wildcard $(BOOK)/*.py) $(RESULTS) $(MEASURED) experiments/_provenance.py experiments/deps.py \
  $(DEPS_lambda_sweep))
BOOK_SOURCES := $(wildcard $(BOOK)/*.md $(BOOK)/*.py $(BOOK)/_config.yml $(BOOK)/_toc.yml $(BOOK)/reference/*.rst $(BOOK)/_ext/*.py)
BUILT := $(BOOK_OUT)/.built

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

$(BUILT): $(BOOK_OUT)/.inputs-stamp $(BOOK_OUT)/.extensions-stamp $(BOOK_SOURCES) $(BOOK_INPUTS) | $(STAMP)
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
	@touch $@

book: $(BUILT)

# --- the lab's 2025 runs --------------------------------------------------------------------
#
# experiments/irma2025_accuracy.py reads files that are not distributed (their repository has
# no license): it is not part of `results`, and its committed outputs are what the chapter
# reads. IRMA4U_DATA names the folder of the files; the script records their sha256.
irma2025: venv
	@test -n "$(IRMA4U_DATA)" || { echo "error: give IRMA4U_DATA=FOLDER, the folder of the lab's 2025 files"; exit 1; }
	$(VPY) experiments/irma2025_accuracy.py --data "$(IRMA4U_DATA)"
	$(VPY) experiments/planning_irma4u.py --data "$(IRMA4U_DATA)"

# The timings of the same files (a measurement, not a derived result, and not part of
# `results`): data/results/bench_irma2025.json, with the sha256 of the files it read.
bench-irma2025: venv
	@test -n "$(IRMA4U_DATA)" || { echo "error: give IRMA4U_DATA=FOLDER, the folder of the lab's 2025 files"; exit 1; }
	$(VPY) experiments/bench_irma2025.py --data "$(IRMA4U_DATA)"

# --- other ---------------------------------------------------------------------------------

bench: venv
	$(VPY) experiments/bench_core.py

bench-calibration: venv
	$(VPY) experiments/bench_calibration.py --routes

bench-guess: venv
	$(VPY) experiments/bench_guess.py

bench-symbolic: venv
	$(VPY) experiments/bench_symbolic.py

bench-startup: venv
	$(VPY) experiments/bench_startup.py --write

bench-search: venv
	$(VPY) experiments/bench_search_random.py

bench-plan: venv
	$(VPY) experiments/bench_plan.py --write

clean:
	rm -rf $(BOOK_OUT) .pytest_cache .hypothesis *.egg-info $(DEPS_MK)
	find . -path ./$(VENV) -prune -o -name __pycache__ -type d -prune -exec rm -rf {} +

distclean: clean
	rm -rf $(VENV)
