# Two commands set everything up on a fresh machine: `make demo` and `make test`.
# Both create .venv when it is missing and install the pinned dependencies and the
# three packages into it (non-editable, so share/ holds the ament index, launch and config).
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
PKGS := ctr_msgs_py ctr_model ctr_rig_driver
PKG_FILES := $(shell find $(PKGS) config -type f \( -name '*.py' -o -name '*.xml' -o -name '*.cfg' -o -name '*.yaml' \) -not -path '*/build/*' 2>/dev/null)

export AMENT_PREFIX_PATH := $(CURDIR)/$(VENV)$(if $(AMENT_PREFIX_PATH),:$(AMENT_PREFIX_PATH))
export PATH := $(CURDIR)/$(VENV)/bin:$(PATH)
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST
export PYTHONDONTWRITEBYTECODE := 1
# one OpenBLAS thread a process: small dense solves, two cores shared by many processes (tests/conftest.py)
export OPENBLAS_NUM_THREADS ?= 1

# The suite runs in two pytest-xdist workers (one per core: most tests wait on other
# processes, so two workers overlap the waits). `make test-load` runs the same suite with
# two busy loops competing for the cores, as on a shared workstation; the loops are killed
# however the suite ends. CTR_TEST_TIMEOUT_SCALE (tests/conftest.py) scales every deadline.
PYTEST := $(PY) -m pytest -q -n 2 -p no:cacheprovider tests
BUSY_LOOP := $(PYTHON) -c 'while True: pass'

.PHONY: all install demo test test-load lint bench soak clean

all: test

$(VENV)/.deps: requirements.txt
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --disable-pip-version-check -r requirements.txt
	@touch $@

# numba compiles the general path's integrator into its cache beside the working tree's source
# (the tests and nodes run from it), in parallel with the installation (about 15 s of CPU).
$(VENV)/.installed: $(VENV)/.deps $(PKG_FILES)
	@PYTHONPATH=ctr_model:ctr_msgs_py $(PY) -m ctr_model.mechanics.cosserat.compile & compiling=$$!; \
	$(PY) -m pip install -q --disable-pip-version-check --no-deps --no-build-isolation --force-reinstall $(addprefix ./,$(PKGS)); \
	installed=$$?; wait $$compiling; compiled=$$?; test $$installed -eq 0 -a $$compiled -eq 0
	@rm -rf $(addsuffix /build,$(PKGS)) $(addsuffix /*.egg-info,$(PKGS))
	@touch $@

install: $(VENV)/.installed

demo: $(VENV)/.installed
	$(PY) -m ctr_rig_driver.demo

test: lint $(VENV)/.installed
	$(PYTEST)

test-load: lint $(VENV)/.installed
	@$(BUSY_LOOP) & one=$$!; $(BUSY_LOOP) & two=$$!; \
	trap 'kill $$one $$two 2>/dev/null' EXIT; \
	echo "test-load: two busy loops (pids $$one $$two) compete for the cores"; \
	$(PYTEST)

lint: $(VENV)/.deps
	$(VENV)/bin/ruff check .

bench: $(VENV)/.installed
	$(PY) benchmarks/bench_mechanics.py
	$(PY) benchmarks/bench_convert.py
	$(PY) benchmarks/bench_latency.py

soak: $(VENV)/.installed
	$(PY) benchmarks/soak.py

clean:
	rm -rf $(VENV) runs build install log
