# Two entry points for a fresh machine (see README):
#   make demo   -- create .venv, install, run the main job (no external data needed)
#   make test   -- create .venv, install with test extras, run the test suite
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
export OMP_NUM_THREADS ?= 1
export MPLBACKEND ?= Agg

.PHONY: demo test venv clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

venv: $(BIN)/python
	$(BIN)/python -m pip install --quiet -e ".[test]"

demo: venv
	$(BIN)/seds-drake demo --out report

test: venv
	$(BIN)/python -m pytest -q

clean:
	rm -rf $(VENV) report build *.egg-info
