# One command to see it work (make demo), one to test it (make test).
# Both create .venv with the pinned ROS 2 Jazzy wheels from PyPI, then build with colcon.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
STAMP := $(VENV)/.installed
BENCH_STAMP := $(VENV)/.bench-installed
# The ROS wheels live in the venv; ament_index needs it on AMENT_PREFIX_PATH.
ROS_ENV := export AMENT_PREFIX_PATH="$(CURDIR)/$(VENV)$${AMENT_PREFIX_PATH:+:$$AMENT_PREFIX_PATH}"; \
	export PATH="$(CURDIR)/$(VENV)/bin:$$PATH"; export VIRTUAL_ENV="$(CURDIR)/$(VENV)"; \
	export PYTHONNOUSERSITE=1
SOURCED := $(ROS_ENV); source install/setup.bash
BUILD_STAMP := install/vehicle_longdyn/share/vehicle_longdyn/package.xml
SOURCES := $(shell find vehicle_longdyn config launch layouts -type f -not -name '*.pyc') setup.py setup.cfg package.xml

.PHONY: venv build demo test test-stock bench soak clean

venv: $(STAMP)
$(STAMP): requirements.txt constraints.txt
	test -x $(VENV)/bin/python || $(PYTHON) -m venv $(VENV)
	$(VENV)/bin/python -m pip install --quiet 'pip==26.3'
	$(VENV)/bin/python -m pip install --quiet -r requirements.txt -c constraints.txt
	touch $@

build: $(BUILD_STAMP)
$(BUILD_STAMP): $(STAMP) $(SOURCES)
	$(ROS_ENV); colcon build --base-paths . --build-base build --install-base install \
	  --event-handlers console_cohesion- summary-
	touch $@

demo: build
	$(SOURCED); $(VENV)/bin/python -m vehicle_longdyn.demo --out out/demo

test: build
	$(SOURCED); colcon test --base-paths . --build-base build --install-base install \
	  --event-handlers console_direct+ --return-code-on-test-failure \
	  --pytest-args -p no:cacheprovider
	$(SOURCED); colcon test-result --test-result-base build --verbose

$(BENCH_STAMP): $(STAMP) benchmarks/requirements.txt
	$(VENV)/bin/python -m pip install --quiet -r benchmarks/requirements.txt -c constraints.txt
	touch $@

# The suite on the versions Ubuntu 24.04 ships as apt packages for our rosdep keys
# (constraints-stock.txt), in its own venv, build and install trees under build/stock.
STOCK := build/stock
STOCK_VENV := $(STOCK)/venv
STOCK_STAMP := $(STOCK_VENV)/.installed
STOCK_NAMES := $(shell sed -n 's/^\([A-Za-z0-9_.-]*\)==.*/\1/p' constraints-stock.txt | paste -sd'|')
STOCK_ENV := export AMENT_PREFIX_PATH="$(CURDIR)/$(STOCK_VENV)"; \
	export PATH="$(CURDIR)/$(STOCK_VENV)/bin:$$PATH"; export VIRTUAL_ENV="$(CURDIR)/$(STOCK_VENV)"; \
	export PYTHONNOUSERSITE=1

$(STOCK_STAMP): requirements.txt constraints.txt constraints-stock.txt
	test -x $(STOCK_VENV)/bin/python || $(PYTHON) -m venv $(STOCK_VENV)
	$(STOCK_VENV)/bin/python -m pip install --quiet 'pip==26.3'
	grep -v -i -E '^($(STOCK_NAMES))(\[[^]]*\])?==' requirements.txt > $(STOCK_VENV)/requirements.txt
	grep -v '^#' constraints-stock.txt >> $(STOCK_VENV)/requirements.txt
	grep -v -i -E '^($(STOCK_NAMES))==' constraints.txt > $(STOCK_VENV)/constraints.txt
	$(STOCK_VENV)/bin/python -m pip install --quiet -r $(STOCK_VENV)/requirements.txt \
	  -c $(STOCK_VENV)/constraints.txt
	touch $@

test-stock: $(STOCK_STAMP)
	$(STOCK_ENV); $(STOCK_VENV)/bin/python --version; $(STOCK_VENV)/bin/python -m pip list \
	  2>/dev/null | grep -i -E '^($(STOCK_NAMES)|numba|llvmlite) '
	$(STOCK_ENV); colcon build --base-paths . --build-base $(STOCK)/build \
	  --install-base $(STOCK)/install --event-handlers console_cohesion- summary-
	$(STOCK_ENV); source $(STOCK)/install/setup.bash; colcon test --base-paths . \
	  --build-base $(STOCK)/build --install-base $(STOCK)/install --event-handlers console_direct+ \
	  --return-code-on-test-failure --pytest-args -p no:cacheprovider
	$(STOCK_ENV); source $(STOCK)/install/setup.bash; colcon test-result \
	  --test-result-base $(STOCK)/build --verbose

bench: build $(BENCH_STAMP)
	$(SOURCED); for b in benchmarks/bench_*.py; do echo "== $$b"; $(VENV)/bin/python $$b || exit 1; done

# Long statistical runs that are not in the suite (the suite has a 200-seed slice).
# The kernel fuzz (issue 14): 4,000 random valid configs drawn x 5,000 steps (about half are
# refused at load: >= 2,000 run, >= 1e7 steps in all); fails on any finding.
# Then the sim's inputs and parameters at soak size (a 10 kHz flood for 60 s, 300 batches of bad
# inputs, 1,000 SetParameters), SIGINT/SIGTERM at 50 random moments of a coast-down, and the
# 1-hour soak of the sim at real_time_factor 0 with a recorder (RSS, rate, CPU; issue 14).
# Every part runs even when one before it fails (a finding of the fuzz must not hide the node's
# figures); the parts that failed are named at the end and make soak then exits 1.
soak: build
	@$(SOURCED); failed=''; \
	  run() { name=$$1; shift; echo "== soak: $$name"; "$$@" || failed="$$failed $$name"; }; \
	  run coverage $(VENV)/bin/python test/soak_coastdown.py; \
	  run kernel_fuzz $(VENV)/bin/python -W ignore test/kernel_fuzz.py --configs 4000 \
	    --steps 5000 --save out/kernel_fuzz_failures.pkl; \
	  run inputs $(VENV)/bin/python -m pytest -q -s -p no:cacheprovider test/soak_inputs.py; \
	  run signals $(VENV)/bin/python test/coastdown_signals.py --trials 50; \
	  run node $(VENV)/bin/python test/soak_node.py --duration 3600 --warm-up 600; \
	  if [ -n "$$failed" ]; then echo "make soak: failed:$$failed"; exit 1; fi; \
	  echo 'make soak: every part passed'

clean:
	rm -rf build install log out
