# lfdtext: two entry points, both idempotent on a fresh Debian machine.
#   make book   set up .venv, execute every notebook, render _build/html
#   make test   set up .venv, unit tests, nbval, strict book build, browser check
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

.PHONY: all book test unit nbval book-strict browser bench sysdeps venv clean

all: book

# --- set-up ----------------------------------------------------------------
$(STAMP): pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e ".[book,test]"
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
test: sysdeps $(STAMP)
	$(MAKE) --no-print-directory unit nbval book-strict browser

unit:
	MPLBACKEND=Agg $(PY) -m pytest tests --ignore=tests/browser -q -p no:cacheprovider

nbval:
	$(PY) -m pytest --nbval-lax notebooks -q -p no:cacheprovider

book-strict:
	rm -rf _build/html _build/.doctrees
	$(VENV)/bin/jupyter-book build . -n -W --keep-going

browser:
	$(PY) -m pytest tests/browser -q -p no:cacheprovider

bench: $(STAMP)
	$(PY) benchmarks/run_all.py

clean:
	rm -rf _build
