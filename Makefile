# orthosis_ntsm: `make demo` and `make test` create .venv on first use and install into it.
#
# Every recipe runs with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (no DDS traffic off the
# loopback) and its own ROS_DOMAIN_ID. Override either on the command line, for example
# `make test ROS_DOMAIN_ID=7`; ROS_DOMAIN_ID may also come from the environment.

PYTHON ?= python3
VENV = .venv
VENV_PY = $(VENV)/bin/python
STAMP = $(VENV)/.orthosis_ntsm-installed
PIP = $(VENV_PY) -m pip --disable-pip-version-check
PYTEST_FLAGS ?= -q -ra --durations=10

SHELL := /bin/bash
.SHELLFLAGS := -euo pipefail -c

export ROS_AUTOMATIC_DISCOVERY_RANGE = LOCALHOST
ifndef ROS_DOMAIN_ID
ROS_DOMAIN_ID := $(shell echo $$(( $$$$ % 90 + 10 )))
endif
export ROS_DOMAIN_ID
# The package's Fast DDS profile (discovery of nodes that start together in ~0.7 s, not
# ~3.7 s; see the file). One of your own, set in the environment, wins.
FASTRTPS_DEFAULT_PROFILES_FILE ?= $(CURDIR)/orthosis_ntsm/ros/fastdds_profile.xml
export FASTRTPS_DEFAULT_PROFILES_FILE

# The editable install runs with PYTHONWARNINGS=ignore to silence setuptools' generic
# 'Editable installation' notice.

.PHONY: all demo test bench lint clean venv

all: test

venv: $(STAMP)

$(STAMP): requirements.txt setup.py setup.cfg package.xml
	@$(PYTHON) -c 'import sys; v = sys.version_info[:2]; \
	  sys.exit(0 if (3, 10) <= v <= (3, 13) else \
	  "error: $(PYTHON) is Python %d.%d; orthosis_ntsm needs Python 3.10 to 3.13 " \
	  "(the ROS 2 Jazzy wheels exist only for those). Run: make PYTHON=python3.12 ..." % v)'
	@rm -f $@
	@if [ ! -x $(VENV_PY) ]; then \
	  echo "creating $(VENV) with $$($(PYTHON) --version)"; \
	  $(PYTHON) -m venv $(VENV); fi
	@echo 'installing requirements.txt into $(VENV) (first use, or after requirements.txt or setup.py changed)'
	@$(PIP) install -q -r requirements.txt
	@PYTHONWARNINGS=ignore $(PIP) install -q -e . --no-deps
	@touch $@

demo: $(STAMP)
	$(VENV_PY) -m orthosis_ntsm.cli.demo --out demo_out

test: $(STAMP)
	$(VENV_PY) -m pytest test $(PYTEST_FLAGS)

bench: $(STAMP)
	@shopt -s nullglob; scripts=(bench/bench_*.py); \
	if [ $${#scripts[@]} -eq 0 ]; then echo "error: no bench/bench_*.py" >&2; exit 1; fi; \
	for script in "$${scripts[@]}"; do \
	  echo "== $$script"; $(VENV_PY) "$$script"; done

lint: $(STAMP)
	$(VENV_PY) -m pytest $(PYTEST_FLAGS) test/test_flake8.py test/test_pep257.py \
	  test/test_copyright.py

clean:
	rm -rf $(VENV) demo_out build .pytest_cache *.egg-info
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
