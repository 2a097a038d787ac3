# Two commands set everything up on a fresh machine:
#   make demo   installs the runtime (no torch) and runs `bislim6d predict` with the
#               shipped model on the example images
#   make test   installs runtime and training extras and runs lint + the test suite,
#               and checks the wheel as a user installs it (.ci/wheel_check.sh)
PYTHON ?= python3
RUNTIME_VENV := .venv-runtime
FULL_VENV := .venv
DEMO_MODEL := models/bislim6d_lmo_lite0_dev100_int8.onnx
WHEEL_DIR := dist

.PHONY: demo test lint runtime-env full-env wheel wheel-check clean

$(RUNTIME_VENV)/bin/python:
	$(PYTHON) -m venv $(RUNTIME_VENV)

$(FULL_VENV)/bin/python:
	$(PYTHON) -m venv $(FULL_VENV)

# The runtime's tests run with the optional OpenVINO backend installed (its tests skip
# without it); the wheel check below runs the runtime without it.
runtime-env: $(RUNTIME_VENV)/bin/python
	$(RUNTIME_VENV)/bin/pip install -q -e ".[test,openvino]"

# torch is pinned to 2.13.0 (a CPU build on this machine's disk) by the [train] extra.
full-env: $(FULL_VENV)/bin/python
	$(FULL_VENV)/bin/pip install -q -e ".[train,test]"

demo: runtime-env
	$(RUNTIME_VENV)/bin/bislim6d predict $(DEMO_MODEL) examples/lmo_synth/test/000000/rgb --verbose

# The wheel that `pip install .` builds, from a clean build/ (stale files never get in).
wheel: $(RUNTIME_VENV)/bin/python
	rm -rf build $(WHEEL_DIR)
	$(RUNTIME_VENV)/bin/pip wheel --no-deps -q -w $(WHEEL_DIR) .

# The wheel installed without -e into fresh venvs: runtime alone (no torch, predict end
# to end) and with [train] (the training commands start).
wheel-check: wheel
	PYTHON=$(PYTHON) bash .ci/wheel_check.sh $(WHEEL_DIR)/bislim6d-*.whl

lint: full-env
	$(FULL_VENV)/bin/ruff check .
	$(FULL_VENV)/bin/ruff format --check .

# The runtime's tests run where torch is not installed; the rest where it is; both on
# every core (pytest-xdist). tests/test_packaging.py reads the wheel's contents
# (BISLIM6D_WHEEL: the one just built).
test: runtime-env full-env lint wheel-check
	$(RUNTIME_VENV)/bin/python -c "import sys, bislim6d.runtime.cli; assert 'torch' not in sys.modules"
	$(RUNTIME_VENV)/bin/python -m pytest tests/runtime -q -n auto
	BISLIM6D_WHEEL="$$(ls $(WHEEL_DIR)/bislim6d-*.whl)" \
	    $(FULL_VENV)/bin/python -m pytest tests -q -n auto --ignore=tests/runtime

clean:
	rm -rf $(RUNTIME_VENV) $(FULL_VENV) runs build $(WHEEL_DIR)
