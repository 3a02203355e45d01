# Two commands on a fresh machine: `make demo` and `make test`.
# Both create .venv (Python 3.11) when it is missing and install the hash-pinned lock file.
PYTHON ?= python3.11
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
PKGS   := src/hls_common src/hls_design src/ballscrew_sim src/hls_controller src/hls_canopen src/hls_commission src/hls_tools src/hls_bringup
# The message package (ament_cmake, rosidl): built with CMake and installed into the venv, which
# is the ament prefix of the PyPI ROS wheels (see the hls_interfaces rule below).
IFACE       := src/hls_interfaces
IFACE_SRCS  := $(IFACE)/CMakeLists.txt $(IFACE)/package.xml $(wildcard $(IFACE)/msg/*.msg) $(wildcard $(IFACE)/action/*.action)
IFACE_BUILD := $(VENV)/build/hls_interfaces
IFACE_STAMP := $(VENV)/.hls_interfaces-installed
JOBS        ?= $(shell nproc 2>/dev/null || echo 2)

.PHONY: all venv interfaces test-deps bench-deps demo test test-fast bench lock clean golden docs lint

all: test

venv: $(STAMP) $(IFACE_STAMP)
interfaces: $(IFACE_STAMP)

$(STAMP): requirements.lock $(foreach p,$(PKGS),$(p)/setup.py)
	@command -v $(PYTHON) >/dev/null || { echo "error: $(PYTHON) not found (Python 3.11 is required)"; exit 1; }
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check --require-hashes --no-deps -r requirements.lock
	@# Console scripts of an earlier package layout would shadow today's: start their folders afresh.
	@rm -rf $(foreach p,$(PKGS),$(VENV)/lib/$(notdir $(p)))
	@find $(BIN) -maxdepth 1 -type l -lname "$(abspath $(VENV))/lib/*" -delete
	$(BIN)/python -m pip install --quiet --disable-pip-version-check --no-deps --no-build-isolation $(foreach p,$(PKGS),-e $(p))
	@# Development installs put console scripts where `ros2 run` looks (lib/<pkg>/<exe>);
	@# link them into .venv/bin as well so that `hls` and the nodes are on the venv's PATH.
	@for exe in $(VENV)/lib/*/*; do case "$$exe" in */python3*) ;; *) [ -x "$$exe" ] && [ -f "$$exe" ] && ln -sf "$$(realpath $$exe)" $(BIN)/$$(basename $$exe);; esac; done; true
	@# Make the venv an ament prefix too (package marker + share/<pkg> pointing at the sources),
	@# so that ament_index and `ros2 run`-style resolution work the same as in a colcon install.
	@mkdir -p $(VENV)/share/ament_index/resource_index/packages
	@for p in $(PKGS); do n=$$(basename $$p); touch $(VENV)/share/ament_index/resource_index/packages/$$n; ln -sfn "$$(realpath $$p)" $(VENV)/share/$$n; done
	@touch $(STAMP)

# hls_interfaces: rosidl_generate_interfaces through CMake with the generators of the lock's
# wheels, installed into the venv prefix: the Python package lands in the venv's
# site-packages, the libraries in .venv/lib (which the wheels' bootstrapper puts on
# LD_LIBRARY_PATH for every venv Python process, so that rosidl's type-support dispatch finds
# them by name) and share/hls_interfaces/msg/*.msg where the bag recorder looks. Rebuilt when
# the lock (the generators) or the package's sources change; the build tree is kept in the venv
# so that a rebuild is incremental and `make clean` removes it with the venv.
$(IFACE_STAMP): $(STAMP) $(IFACE_SRCS)
	@command -v cmake >/dev/null || { echo "error: cmake not found (needed to build $(IFACE)): apt-get install cmake, or pip install cmake"; exit 1; }
	@command -v cc >/dev/null && command -v c++ >/dev/null || { echo "error: a C and C++ compiler (cc, c++) is needed to build $(IFACE): apt-get install gcc g++"; exit 1; }
	@$(BIN)/python -c "import os, sysconfig, sys; h = os.path.join(sysconfig.get_paths()['include'], 'Python.h'); os.path.isfile(h) or sys.exit('error: ' + h + ' is missing: the Python 3.11 headers are needed to build $(IFACE) (python3.11-dev)')"
	@# Files of an earlier install (a message since removed) would stay importable: remove them
	@# first, and only those inside this venv (a copied venv's manifest names another one's).
	@test ! -f $(IFACE_BUILD)/install_manifest.txt || grep "^$(abspath $(VENV))/" $(IFACE_BUILD)/install_manifest.txt | xargs -r rm -f
	AMENT_PREFIX_PATH="$(abspath $(VENV))" cmake -S $(IFACE) -B $(IFACE_BUILD) -DCMAKE_BUILD_TYPE=Release \
	  -DBUILD_TESTING=OFF -DCMAKE_INSTALL_PREFIX="$(abspath $(VENV))" -DPython3_EXECUTABLE="$(abspath $(BIN))/python3" \
	  --log-level=WARNING >/dev/null
	AMENT_PREFIX_PATH="$(abspath $(VENV))" cmake --build $(IFACE_BUILD) --parallel $(JOBS) >/dev/null
	cmake --install $(IFACE_BUILD) >/dev/null
	@touch $(IFACE_STAMP)

# `make demo VIEW=1` starts the live view (Foxglove WebSocket, ws://127.0.0.1:8765) with each run.
demo: venv
	$(BIN)/hls demo --out runs/latest $(if $(VIEW),--view)

# System packages beyond the venv, installed from Debian's packages when missing and this runs
# as root (CI does); otherwise the command is named.
# $(call apt_install,COMMAND,PACKAGES,WHAT NEEDS THEM)
define apt_install
@command -v $(1) >/dev/null 2>&1 || { \
  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then \
    echo "installing $(2) (apt-get) for $(3)"; \
    apt-get install -y -q --no-install-recommends $(2) >/dev/null 2>&1 \
      || { apt-get update -q >/dev/null && apt-get install -y -q --no-install-recommends $(2) >/dev/null; } \
      || { echo "error: apt-get could not install $(2)"; exit 1; }; \
  else \
    echo "note: $(1) is missing; as root: apt-get install $(2) ($(3) needs it)"; \
  fi; }
endef

# iptables, for the packet-loss test across two network namespaces
# (tests/reliability/test_two_hosts.py).
test-deps:
	$(call apt_install,iptables,iptables,the packet-loss test)
	$(call apt_install,chromium,chromium,the docs site's rendering test (tests/docs))

# Octave with its control package: `bench design` times ncfsyn alone on the same problems in
# the same run (bench/octave_ncfsyn.py); without it the baseline is a documented constant.
bench-deps:
	$(call apt_install,octave-cli,octave octave-control,the design benchmark's Octave baseline)

# Two runs: the tests on TEST_WORKERS pytest-xdist workers (one test file per worker at a time,
# so that a module's fixture runs once), then the `serial` ones (judged against the wall
# clock) alone. Both always run; the exit status is the first failing run's. Running the
# serial ones beside the workers, even with the workers at nice 19, saved nothing (the suite
# is CPU-bound) and starved the workers.
TEST_WORKERS ?= $(JOBS)
test: venv test-deps
	@status=0; \
	echo "make test: the tests on $(TEST_WORKERS) workers, then the serial ones alone"; \
	$(BIN)/python -m pytest -n $(TEST_WORKERS) --dist loadfile -m "not serial" --durations=10 || status=$$?; \
	$(BIN)/python -m pytest -m serial --durations=5 || { [ $$status != 0 ] || status=$$?; }; \
	exit $$status

# Quick iteration: the tests without DDS and without processes, builds or clusters (markers
# `ros` and `slow` in pyproject.toml). `make test` runs every test.
test-fast: venv
	$(BIN)/python -m pytest -m "not ros and not slow"

bench: venv bench-deps
	$(BIN)/python -m bench

# The docs site (mkdocs.yml) into site/, warnings as errors. The reference, benchmarks and
# changelog pages are generated by docsgen/hooks.py during the build (the benchmarks page from
# runs/bench/bench.json when `make bench` wrote one; HLS_BENCH_JSON names another).
docs: venv
	NO_MKDOCS_2_WARNING=1 $(BIN)/python -m mkdocs build --strict --quiet --site-dir site

# The code-quality gate: ruff's rules and its formatter on the whole tree (settings in
# pyproject.toml) and mypy on the packages typed so far (files and settings there too).
lint: venv
	$(BIN)/python -m ruff check .
	$(BIN)/python -m ruff format --check .
	$(BIN)/python -m mypy

# Regenerate the golden bags in tests/data/ from the project's own runs.
golden: venv
	$(BIN)/python -m tests.make_golden

# Recompile requirements.lock from requirements.in (needs network access to PyPI).
# pip-tools lives in a venv of its own: installed into .venv it would upgrade pip there, and a
# newer pip installs the packages as PEP 660 editables, without the lib/<pkg>/<exe> scripts
# that `ros2 run`-style resolution (hls run) looks for.
LOCK_VENV := .venv-lock
lock:
	@test -x $(LOCK_VENV)/bin/pip-compile || { $(PYTHON) -m venv $(LOCK_VENV) && $(LOCK_VENV)/bin/python -m pip install --quiet pip-tools; }
	$(LOCK_VENV)/bin/pip-compile --quiet --generate-hashes --allow-unsafe --strip-extras \
	  --no-emit-index-url --no-emit-find-links -o requirements.lock requirements.in

clean:
	rm -rf $(VENV) $(LOCK_VENV) ros2_ws/build ros2_ws/install ros2_ws/log runs site .pytest_cache
