# One-stop entry points. `make run` and `make test` set up .venv themselves.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test test-vcan lint venv clean

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -e '.[test]'
	touch $(STAMP)

venv: $(STAMP)

run: $(STAMP)
	$(BIN)/aseha run $(ARGS)

test: $(STAMP)
	$(BIN)/ruff check plant_sim ecu_emulator tests benchmarks tools
	$(BIN)/mypy
	$(BIN)/pytest -q $(PYTEST_ARGS)

# The vcan-marked tests on a real SocketCAN vcan0: on this host if it has one, else in a small VM
# (tools/vm/run.sh; this machine's kernel has no CAN). See docs/vm.md.
test-vcan: $(STAMP)
	bash tools/vm/test-vcan.sh

clean:
	rm -rf build firmware/build .pytest_cache .mypy_cache .ruff_cache
