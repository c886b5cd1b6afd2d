# One-stop entry points. `make run` and `make test` set up .venv themselves.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test lint venv clean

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

clean:
	rm -rf build firmware/build .pytest_cache .mypy_cache .ruff_cache
