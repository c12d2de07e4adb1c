# Two commands do all set-up on a fresh clone with only python3:
#   make test   create .venv, install, run the test suite
#   make demo   create .venv, install, run the main job
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: test test-fast demo bench install browser clean

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	@# uv with pip's own settings (pip without uv); torch pinned to 2.13.0, checked to be the CPU build
	$(BIN)/python tools/venv_install.py $(VENV) test,learning,export,render,web,ray,bench,franka,ur
	@touch $(STAMP)

install: $(STAMP)

# The browser tuner's test drives Debian's chromium with chromedriver (never a browser downloaded at test time):
# as root with apt-get they are installed here, elsewhere that test skips and says what to install.
browser:
	@if [ ! -x /usr/bin/chromium ] || [ ! -x /usr/bin/chromedriver ]; then \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	    echo "installing Debian's chromium and chromium-driver for the browser tuner test"; \
	    export DEBIAN_FRONTEND=noninteractive; \
	    apt-get install -y -qq chromium chromium-driver >/dev/null 2>&1 || \
	    { apt-get update -qq && apt-get install -y -qq chromium chromium-driver >/dev/null; } || \
	    echo "note: apt-get could not install chromium: the browser tuner test will skip"; \
	  else echo "note: no /usr/bin/chromium: the browser tuner test will skip (apt-get install chromium chromium-driver)"; fi; \
	fi

# Two passes: the suite in PYTEST_WORKERS processes (pytest-xdist), then the timing-sensitive tests (marker
# `serial`: wall-clock leases, a terminal or a browser against a live runtime, loop timing) alone. Both always run.
PYTEST_WORKERS ?= 2
# the serial pass collects only the files that mark a test serial (the others' imports, torch and Ray among them,
# would cost it seconds for nothing)
SERIAL_FILES := $(shell grep -l "mark\.serial" tests/test_*.py)
# The package's bytecode, compiled before the suite's ~400 interpreters start; and bytecode written for a module no
# one compiled yet (tools/venv_install.py compiles the ones in use): where PYTHONDONTWRITEBYTECODE is set (this machine's
# environment) each interpreter compiled every module it imports from source again (~0.3 s CPU a `gac run`).
unexport PYTHONDONTWRITEBYTECODE
PYC := $(BIN)/python -m compileall -q -j 0 gac_runtime tests
# numba's kernels compiled into their cache by two processes before the suite's start (else each of its first dozen
# processes compiles them: ~25 s of CPU each); again only when a kernel module changed
KERNELS := $(VENV)/.kernels
$(KERNELS): $(STAMP) gac_runtime/core/kernels.py gac_runtime/core/tick.py
	@$(BIN)/python tools/warm_kernels.py
	@touch $(KERNELS)

test: $(STAMP) browser $(KERNELS)
	@$(PYC)
	@fail=0; \
	$(BIN)/python -m pytest -q -n $(PYTEST_WORKERS) -m "not serial" --durations=10 || fail=1; \
	$(BIN)/python -m pytest -q -m serial --durations=5 $(SERIAL_FILES) || fail=1; \
	exit $$fail

# The inner loop: the suite without the end-to-end runs and long sweeps (markers slow, long), in parallel.
test-fast: $(STAMP) $(KERNELS)
	@$(PYC)
	$(BIN)/python -m pytest -q -n $(PYTEST_WORKERS) -m "not slow and not long and not serial" --durations=5

demo: $(STAMP)
	$(BIN)/gac demo

bench: $(STAMP)
	@for b in benchmarks/*.py; do echo "# $$b"; $(BIN)/python $$b || exit 1; done

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache .hypothesis
