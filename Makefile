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

.PHONY: all book test unit nbval book-strict executed browser wheel-check bench sysdeps venv clean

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
book: sysdeps $(STAMP)
	$(VENV)/bin/jupyter-book build . --keep-going
	@echo "The book is at file://$(CURDIR)/_build/html/index.html"

# --- tests -------------------------------------------------------------------
# The unit tests and the strict build are independent and each runs on one
# core (one BLAS thread), so they run side by side; the wheel check (mostly
# waiting on pip, at low priority) runs beside them; the per-chapter checks and
# the browser check read the build and follow it.
test: sysdeps $(STAMP)
	$(MAKE) --no-print-directory -j3 --output-sync=target unit book-strict wheel-check
	$(MAKE) --no-print-directory executed browser

unit:
	MPLBACKEND=Agg $(PY) -m pytest tests lfdtext --doctest-modules --ignore=tests/browser --ignore=tests/book -q -p no:cacheprovider --durations=15

# Not part of `make test`: the strict build already executes every notebook
# and fails on any error, and `executed` checks its executed copies chapter by
# chapter. nbval is kept for running one chapter on its own:
#   make nbval NB=notebooks/gmm.ipynb
NB ?= notebooks
nbval:
	$(PY) -m pytest --nbval-lax $(NB) -q -p no:cacheprovider

book-strict:
	rm -rf _build/html _build/.doctrees _build/jupyter_execute
	$(VENV)/bin/jupyter-book build . -n -W --keep-going

executed:
	$(PY) -m pytest tests/book -q -p no:cacheprovider

browser:
	$(PY) -m pytest tests/browser -q -p no:cacheprovider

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
