# Every target makes .venv if it is missing and installs the project into it.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
DEMO_DIR ?= demo-out

.PHONY: demo test bench clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

# The main job on the virtual lab: record one test, then analyse it (report in $(DEMO_DIR)/results).
demo: $(STAMP)
	$(BIN)/acquire --sim --out $(DEMO_DIR)/session.h5 --overwrite
	$(BIN)/analyze $(DEMO_DIR)/session.h5 --out $(DEMO_DIR)/results
	@echo "report: $(DEMO_DIR)/results/report.html"

# One BLAS thread per process: the suite runs numba kernels beside small dense solves on 2 cores.
test: $(STAMP)
	OPENBLAS_NUM_THREADS=1 $(BIN)/python -m pytest -q

bench: $(STAMP)
	for b in benchmarks/*.py; do $(BIN)/python $$b; done

clean:
	rm -rf $(VENV) $(DEMO_DIR) build *.egg-info
