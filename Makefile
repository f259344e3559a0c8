# The two commands of the README: `make demo` and `make test`.
# Each builds .venv when it is missing, rebuilds it when the dependency lists change and
# re-installs the package (a real `pip install .`) when its sources change.

PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
DEPS_STAMP := $(VENV)/.deps-stamp
PKG_STAMP := $(VENV)/.pkg-stamp
PKG_SOURCES := $(shell find bendpath_ros config launch scripts resource -type f -not -name '*.pyc' 2>/dev/null) setup.py setup.cfg package.xml
PYTEST_ARGS ?=

export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST
export PIP_DISABLE_PIP_VERSION_CHECK := 1

.PHONY: all venv install test lint demo bench clean

all: test

$(DEPS_STAMP): requirements.txt requirements-test.txt
	@if [ ! -x $(PY) ]; then echo "creating $(VENV)"; $(PYTHON) -m venv $(VENV) && \
		echo 'export AMENT_PREFIX_PATH="$$VIRTUAL_ENV$${AMENT_PREFIX_PATH:+:$$AMENT_PREFIX_PATH}"' \
		>> $(VENV)/bin/activate; fi
	flock $(VENV)/.lock $(PY) -m pip install -q -r requirements.txt -r requirements-test.txt
	@rm -f $(PKG_STAMP)
	@touch $@

$(PKG_STAMP): $(DEPS_STAMP) $(PKG_SOURCES)
	flock $(VENV)/.lock $(PY) -m pip install -q --no-deps --no-build-isolation --force-reinstall .
	@touch $@

venv: $(DEPS_STAMP)

install: $(PKG_STAMP)

# -P keeps the source tree off sys.path: the tests exercise the installed package.
test: $(PKG_STAMP)
	$(PY) -P -m pytest -q test $(PYTEST_ARGS)

lint: $(DEPS_STAMP)
	$(VENV)/bin/ruff check bendpath_ros test launch setup.py

demo: $(PKG_STAMP)
	$(VENV)/bin/bendpath demo

bench: $(PKG_STAMP)
	$(VENV)/bin/bendpath bench

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache
