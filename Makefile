# Set-up and the project's standing jobs. `make demo` and `make test` are the README's two
# commands: each sets everything up first, so they work on a fresh machine.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
# Debian packages the Python stack needs at run time: the libraries open3d links against
# (only libusb-1.0-0 was missing on a fresh machine of this kind; the rest are checked anyway).
SYSTEM_PACKAGES := libusb-1.0-0 libgl1 libegl1 libx11-6 libudev1 libgomp1
OUT ?= out

.PHONY: setup system-packages demo lint mypy test bench bench-sim bench-perception bench-retrieve eval results clean

setup: $(VENV)/.installed

system-packages:
	@missing=""; for p in $(SYSTEM_PACKAGES); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $$missing; fi

# The last steps compile the numba kernels (the closed-form IK, a line's Newton step) into
# execution/__pycache__ (numba's on-disk cache, about 10 s once), so no later process compiles them.
$(VENV)/.installed: pyproject.toml | system-packages
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -e '.[dev]'
	$(BIN)/python -c "from shelfpick.execution import line_newton; line_newton.compile_kernels()"
	touch $@

demo: setup
	$(BIN)/shelfpick demo --force --out $(OUT)/demo

# Lint, format check and type check (.ci/run runs it before the tests); settings in pyproject.toml.
lint: setup
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/python .ci/mypy.py

# The type check alone: mypy on the package as it installs (why a script: see above [tool.mypy]).
mypy: setup
	$(BIN)/python .ci/mypy.py

test: setup
	$(BIN)/python -m pytest -n 2 -q

bench: setup
	$(BIN)/shelfpick bench planners --out $(OUT)/bench-planners --force

bench-sim: setup
	$(BIN)/shelfpick bench sim --n 10 --instances 30 --algo optimal local --out $(OUT)/bench-sim --force

bench-retrieve: setup
	$(BIN)/shelfpick bench retrieve --out $(OUT)/bench-retrieve --force

bench-perception: setup
	$(BIN)/shelfpick bench perception --n 5 8 10 --instances 30 --out $(OUT)/bench-perception --force

eval: setup
	$(BIN)/shelfpick eval --n 5 8 --instances 30 --algo local global optimal robust --perception noise --out $(OUT)/eval

# docs/results.md and its plots from fresh runs (about an hour on 2 cores at the defaults). A quick
# version: make results RESULTS_INSTANCES=2 RESULTS_SEEDS=1 RESULTS_OUT=out/results-quick.
# eval continues an interrupted sweep (--resume); delete RESULTS_OUT to measure afresh.
RESULTS_OUT ?= $(OUT)/results
RESULTS_PAGE ?= docs/results.md
RESULTS_INSTANCES ?= 30
RESULTS_SEEDS ?= 1 2 3 4 5
RESULTS_SIM_N ?= 10
RUNS = $(RESULTS_OUT)
results: setup
	$(BIN)/shelfpick bench planners --n 7 10 13 16 --instances $(RESULTS_INSTANCES) --seed 0 --out $(RUNS)/bench-planners --force
	$(BIN)/shelfpick bench planners --n 32 --width 1.0 --instances $(RESULTS_INSTANCES) --seed 0 --algo optimal local global --out $(RUNS)/bench-planners-n32 --force
	$(BIN)/shelfpick bench planners --n 50 --width 1.5 --instances $(RESULTS_INSTANCES) --seed 0 --algo optimal local --out $(RUNS)/bench-planners-n50 --force
	$(BIN)/shelfpick bench sim --n $(RESULTS_SIM_N) --instances $(RESULTS_INSTANCES) --algo optimal local --out $(RUNS)/bench-sim --force
	$(BIN)/shelfpick eval --n 5 8 --instances $(RESULTS_INSTANCES) --algo local global optimal robust --perception noise --resume --out $(RUNS)/eval-noise
	$(BIN)/shelfpick eval --n 5 8 --instances $(RESULTS_INSTANCES) --algo robust global --perception sim-camera --resume --out $(RUNS)/eval-sim-camera
	$(BIN)/shelfpick eval --n 5 8 --instances $(RESULTS_INSTANCES) --algo robust --perception sim-camera --appearance printed --resume --out $(RUNS)/eval-printed
	$(BIN)/shelfpick bench perception --n 5 8 10 --instances $(RESULTS_INSTANCES) --detector geometric hybrid --out $(RUNS)/bench-perception --force
	$(BIN)/shelfpick bench perception --n 5 8 10 --instances $(RESULTS_INSTANCES) --appearance printed --detector geometric hybrid learned --out $(RUNS)/bench-perception-printed --force
	$(BIN)/shelfpick dataset photos --out $(RUNS)/photos --force
	$(BIN)/shelfpick bench perception --n 5 8 10 --instances $(RESULTS_INSTANCES) --textures $(RUNS)/photos --detector geometric hybrid --out $(RUNS)/bench-perception-photos --force
	$(BIN)/shelfpick bench retrieve --n 8 --seeds $(RESULTS_SEEDS) --out $(RUNS)/bench-retrieve --force
	$(BIN)/shelfpick bench motion --instances $(RESULTS_INSTANCES) --seed 0 --out $(RUNS)/bench-motion --force
	$(BIN)/shelfpick bench twin --n 8 --instances $(RESULTS_INSTANCES) --seed 0 --out $(RUNS)/bench-twin --force
	$(BIN)/shelfpick report $(RUNS) --results-page $(RESULTS_PAGE) --force

clean:
	rm -rf $(VENV) $(OUT) *.egg-info build/mypy-path .mypy_cache .ruff_cache
