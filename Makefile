# Entry points: `make demo`, `make test` (every test: CI) and `make test-quick` (the tests not
# marked slow, ray or render: under a minute). All work from a clean clone.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: demo test test-quick gpu-bench

$(PY):
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip

$(STAMP): pyproject.toml | $(PY)
	$(PY) -m pip install -q -e '.[test]'
	touch $(STAMP)

demo: $(STAMP)
	bash scripts/demo.sh $(PY)

test: $(STAMP)
	bash scripts/gl-check.sh
	$(PY) -m pytest -q

# the quick loop while editing: no slow, Ray or rendering tests (markers in pyproject.toml)
test-quick: $(STAMP)
	$(PY) -m pytest -q -m "not slow and not ray and not render"

# on a machine with one CUDA GPU: Warp beside the CPU for both workloads (scripts/gpu-bench.sh)
gpu-bench: $(STAMP)
	bash scripts/gpu-bench.sh $(PY) results/gpu-bench
