# lfdtext: two entry points, both idempotent on a fresh Debian machine.
#   make book   set up .venv, execute every notebook, render _build/html
#   make test   set up .venv; unit tests, the strict book build (executes
#               every notebook once) and the wheel check side by side;
#               per-chapter checks of the executed notebooks; browser check
SHELL := /bin/bash
PYTHON ?= python3.11
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
SYSSTAMP := $(VENV)/.sysdeps
SYSTEM_PACKAGES := chromium chromium-driver libosmesa6 libegl-mesa0 libgl1-mesa-dri fonts-wqy-microhei
export MUJOCO_GL ?= egl
export PYOPENGL_PLATFORM ?= egl
export PYDEVD_DISABLE_FILE_VALIDATION := 1
# one BLAS thread: the models here are many small factorisations, which
# threaded OpenBLAS slows down on a two-core machine
export OPENBLAS_NUM_THREADS ?= 1

.PHONY: all book test book-checks unit typecheck nbval claims book-strict executed outputs-reference browser browser-typesetting browser-pages wheel-check bench sysdeps venv clean

all: book

# --- set-up ----------------------------------------------------------------
$(STAMP): pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e ".[book,test,robot,plot,fast,cluster]"
	$(PY) -m ipykernel install --sys-prefix --name python3 --display-name "Python 3 (lfdtext)" >/dev/null
	@touch $@

venv: $(STAMP)

# System packages: headless Chromium (browser check), Mesa EGL/OSMesa (MuJoCo
# offscreen rendering), a CJK font (figures with the poem's characters).
sysdeps:
	@missing=""; for p in $(SYSTEM_PACKAGES); do \
	  dpkg-query -W -f='$${Status}' $$p 2>/dev/null | grep -q "install ok installed" || missing="$$missing $$p"; \
	done; \
	if [ -n "$$missing" ]; then \
	  if [ "$$(id -u)" = 0 ]; then \
	    echo "installing system packages:$$missing"; \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $$missing >/dev/null; \
	  else \
	    echo "missing system packages:$$missing (run as root or: sudo apt-get install$$missing)"; exit 1; \
	  fi; \
	fi

# --- the book --------------------------------------------------------------
# REPOSITORY_URL=<https address of the repository on GitHub, GitLab or Bitbucket>
# links every page to its source, its issues and its edit page; without it the
# book names no repository.
REPOSITORY_URL ?=
# notebooks executed at once, by as many Sphinx reader processes
# (book/build.py; book/_ext/lfdtext_parallel.py orders them longest first)
BUILD_JOBS ?= 2
REPO_CONFIG := _build/_config.repository.yml
BOOK_CONFIG = $(if $(REPOSITORY_URL),--config $(REPO_CONFIG),)
define repo_config
	@if [ -n "$(REPOSITORY_URL)" ]; then $(PY) book/_ext/with_repository.py "$(REPOSITORY_URL)" $(REPO_CONFIG) >/dev/null; fi
endef

book: sysdeps $(STAMP)
	$(repo_config)
	$(PY) book/build.py --jobs $(BUILD_JOBS) build . $(BOOK_CONFIG) --keep-going
	@echo "The book is at file://$(CURDIR)/_build/html/index.html"

# --- tests -------------------------------------------------------------------
# The unit tests (two processes), the strict build (two notebooks at a time,
# BUILD_JOBS), the wheel check (mostly waiting on pip) and the type check
# (about 25 s of one core from an empty cache, 1 s after; both at low
# priority) are independent and run side by side; as soon as the build is
# done, the per-chapter checks (claims and outputs) and the browser check read
# it, while the unit tests may still run.
test: sysdeps $(STAMP)
	$(MAKE) --no-print-directory -j4 --output-sync=target unit wheel-check typecheck book-checks

book-checks:
	$(MAKE) --no-print-directory book-strict
	$(MAKE) --no-print-directory executed browser

# two pytest-xdist processes, a test file each at a time (its module fixtures
# computed once), a little below the build in priority: the build and the
# browser check after it are the longer chain, and the unit tests fill the gaps
unit:
	MPLBACKEND=Agg nice -n 3 $(PY) -m pytest tests lfdtext --doctest-modules --ignore=tests/browser --ignore=tests/book --ignore=tests/test_claims.py -q -p no:cacheprovider -n 2 --dist loadfile --durations=15

# mypy on the modules listed under `files` in pyproject.toml's [tool.mypy]
# (its settings are there too; its cache is _build/mypy)
typecheck: $(STAMP)
	nice -n 10 $(PY) -m mypy

# The strict build executes every notebook once; `executed` then checks the
# executed copies chapter by chapter: every cell ran, the hidden claim checks
# ran, and every printed and glued output equals its reference under nbval's
# conventions: its sanitize file (format and parser), its cell tags, images
# not compared (tests/book/outputs.py). A second
# execution by nbval itself would add the build's ~5.5 minutes of notebook
# execution to `make test`. nbval runs one chapter on its own (executing it,
# outputs not compared: the repository's notebooks carry none):
#   make nbval NB=notebooks/gmm.ipynb
NB ?= notebooks
nbval:
	$(PY) -m pytest --nbval-lax $(NB) -q -p no:cacheprovider

# The strict build's kernels mutation-test every assert of the chapters as
# they run it (tests/book/claims.py, loaded by an IPython start-up file in the
# build's own IPYTHONDIR); tests/test_claims.py reads the verdicts.
CLAIMS := _build/claims
IPYDIR := _build/ipython
# $(call claims_kernel,IPYTHONDIR,VERDICTS): a fresh IPython folder whose
# start-up file installs the harness, and an empty folder for the verdicts;
# $(call claims_env,IPYTHONDIR,VERDICTS): the environment kernels find them by.
define claims_kernel
	rm -rf $(2) $(1)
	mkdir -p $(1)/profile_default/startup
	cp tests/book/claims_startup.py $(1)/profile_default/startup/50-lfdtext-claims.py
endef
claims_env = IPYTHONDIR=$(CURDIR)/$(1) LFDTEXT_CLAIMS_DIR=$(CURDIR)/$(2) LFDTEXT_CLAIMS_HARNESS=$(CURDIR)/tests/book

# One chapter's claim checks, mutation-tested by hand (executes it under nbval):
#   make claims NB=notebooks/gmm.ipynb
claims: $(STAMP)
	$(call claims_kernel,_build/ipython-nbval,_build/claims-nbval)
	$(call claims_env,_build/ipython-nbval,_build/claims-nbval) MPLBACKEND=Agg \
	$(PY) -m pytest --nbval-lax $(NB) -q -p no:cacheprovider
	LFDTEXT_CLAIMS_DIR=$(CURDIR)/_build/claims-nbval LFDTEXT_CLAIMS_CHAPTERS=$(NB) \
	$(PY) -m pytest tests/test_claims.py -q -p no:cacheprovider

book-strict:
	rm -rf _build/html _build/.doctrees _build/jupyter_execute
	$(call claims_kernel,$(IPYDIR),$(CLAIMS))
	$(repo_config)
	$(call claims_env,$(IPYDIR),$(CLAIMS)) \
	$(PY) book/build.py --jobs $(BUILD_JOBS) build . $(BOOK_CONFIG) -n -W --keep-going

executed:
	$(PY) -m pytest tests/book tests/test_claims.py -q -p no:cacheprovider

# Renew the reference outputs the executed chapters are compared with
# (tests/book/outputs), from the last build; commit the diff with the change
# that moved the numbers.
outputs-reference:
	cd tests/book && ../../$(PY) -c "import sys; from pathlib import Path; \
	from outputs import write_references; from test_executed_notebooks import EXECUTED, _chapter_notebooks; \
	[print(p) for p in write_references(EXECUTED, _chapter_notebooks())]"

# Two Chromium sessions side by side: the typesetting measurements and the
# recorder page, and the rest (pages, API reference, animations).
BROWSER_FIRST := tests/browser/test_typesetting.py tests/browser/test_recorder.py
browser:
	$(MAKE) --no-print-directory -j2 --output-sync=target browser-typesetting browser-pages

browser-typesetting:
	$(PY) -m pytest $(BROWSER_FIRST) -q -p no:cacheprovider

browser-pages:
	$(PY) -m pytest tests/browser -q -p no:cacheprovider $(addprefix --ignore=,$(BROWSER_FIRST))

# The package as a user installs it: build the sdist and wheel, twine check,
# install into a clean venv outside the repository (core dependencies, then
# the extra robot; wheels from _build/wheelhouse, filled once) and run there.
wheel-check: $(STAMP)
	nice -n 10 $(PY) tests/wheel/check_wheel.py

# every benchmark runs twice: in the user's default environment (the global
# OPENBLAS_NUM_THREADS=1 above is removed unless the user set it) and under one thread
bench: $(STAMP)
	$(if $(filter file,$(origin OPENBLAS_NUM_THREADS)),env -u OPENBLAS_NUM_THREADS) $(PY) benchmarks/run_all.py

clean:
	rm -rf _build
