# driftproc: quick start is `make demo` and `make test` (only Python 3.11 and make needed).
PYTHON ?= python3.11
VENV   ?= .venv
BIN    := $(VENV)/bin
DP     := $(BIN)/driftproc
OUT    ?= out
CONFIG ?= configs/default.toml
# Batch: every folder under DEPLOYMENTS is one deployment; outputs go to $(OUT)/batch/<name>/
DEPLOYMENTS ?= sample_data/deployments

EXTRAS ?= test,bench,lint,eco,aot
# the versions the test suite last passed with (refresh: make lock)
CONSTRAINTS ?= constraints.txt
# make test: every test, the corruption matrix on every 8th real log (make test-full: all 128)
TEST_ENV ?= DRIFTPROC_CORRUPTION_EVERY=8
PYTEST_WORKERS ?= 2

.PHONY: demo test test-full lint lock venv bench batch clean help
help:
	@echo "make demo      - install into $(VENV) and run every stage over sample_data/"
	@echo "make test      - the test suite (corruption matrix on every 8th real log), 2 processes"
	@echo "make test-full - the whole test suite with the full corruption matrix"
	@echo "make lint      - ruff (pyflakes, pycodestyle, bugbear, pyupgrade, isort, numpy docstrings) and mypy"
	@echo "make lock      - refresh $(CONSTRAINTS) from the installed versions (after tests pass)"
	@echo "make batch  - process every deployment folder under DEPLOYMENTS (make -j4 batch)"
	@echo "make bench  - run the benchmarks in benchmarks/"

$(BIN)/python:
	@command -v $(PYTHON) >/dev/null 2>&1 || { echo "error: $(PYTHON) not found (set PYTHON=...)" >&2; exit 1; }
	$(PYTHON) -m venv $(VENV)

$(VENV)/.installed: pyproject.toml $(CONSTRAINTS) | $(BIN)/python
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -c $(CONSTRAINTS) -e ".[$(EXTRAS)]"
	@# the large-input kernels compiled ahead of time (~20 s; needs a C compiler): optional
	@$(DP) build-kernels 2>/dev/null || echo "note: kernels not built ahead of time (no C compiler?): large inputs use numba's JIT"
	@touch $@

venv: $(VENV)/.installed

test: $(VENV)/.installed
	$(TEST_ENV) $(BIN)/python -m pytest -q -n $(PYTEST_WORKERS)

test-full: $(VENV)/.installed
	$(BIN)/python -m pytest -q -n $(PYTEST_WORKERS)

lint: $(VENV)/.installed
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/mypy

# the exact versions installed now, for reproducible installs (run after `make test` passed)
lock: $(VENV)/.installed
	$(BIN)/python -m pip freeze --exclude-editable | grep -v '^driftproc' > $(CONSTRAINTS).tmp
	mv $(CONSTRAINTS).tmp $(CONSTRAINTS)

demo: $(VENV)/.installed
	@mkdir -p $(OUT)
	$(DP) run sample_data/deployments/citybeach -o $(OUT)/citybeach --overwrite --keep-stages --config configs/citybeach.toml
	$(DP) noise sample_data/stationary/stationary.nmea -o $(OUT)/noise --overwrite \
	    --deployment $(OUT)/citybeach/gaps.parquet
	$(DP) export $(OUT)/citybeach/velocity.parquet -o $(OUT)/citybeach/velocity.nc --overwrite
	@echo "--- a real field day (car, car park, walk, two drifts, walk back): windows from the sheet, then found alone"
	$(DP) run sample_data/fieldday/D01.nmea -o $(OUT)/fieldday_sheet --overwrite \
	    --deployments sample_data/fieldday/deployments.csv
	$(DP) run sample_data/fieldday/D01.nmea -o $(OUT)/fieldday_auto --overwrite
	$(DP) simulate run --height 1.0 --period 10 --roller 4 --parachutes 2 --current -0.5 \
	    -o $(OUT)/sim_run.parquet --overwrite
	@echo
	@echo "demo outputs are in $(OUT)/:"
	@find $(OUT) -maxdepth 2 -type f | sort | sed 's/^/  /'

# ---- batch over deployment folders: reruns only what changed ---------------------------
DEPLOY_DIRS := $(wildcard $(DEPLOYMENTS)/*/)
DEPLOY_OUTS := $(patsubst $(DEPLOYMENTS)/%/,$(OUT)/batch/%/velocity.parquet,$(DEPLOY_DIRS))
batch: $(DEPLOY_OUTS)
.SECONDEXPANSION:
$(OUT)/batch/%/velocity.parquet: $$(wildcard $(DEPLOYMENTS)/%/*) $(CONFIG) | $(VENV)/.installed
	$(DP) -q run $(DEPLOYMENTS)/$* -o $(OUT)/batch/$* --overwrite --config $(CONFIG)

bench: $(VENV)/.installed
	$(BIN)/python benchmarks/bench_ingest.py
	$(BIN)/python benchmarks/bench_run.py
	$(BIN)/python benchmarks/bench_sim.py
	$(BIN)/python benchmarks/bench_batch.py

clean:
	rm -rf $(OUT) .pytest_cache
