# Quick start: `make demo` and `make test` (each sets up .venv first).
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: install test demo bench reproduce lint clean

install: $(STAMP)

$(STAMP): pyproject.toml
	@$(PYTHON) -c 'import sys; assert sys.version_info >= (3, 11), "Python >= 3.11 is required, found " + sys.version.split()[0]'
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test,baselines]'
	@touch $(STAMP)

lint: install
	$(BIN)/lint-imports

test: install lint
	$(BIN)/python -m pytest -q

demo: install
	$(BIN)/fleet plan scenarios/single-auv.toml --plot out/demo.png

bench: install
	$(BIN)/fleet bench planner --reference

reproduce: install
	$(BIN)/fleet reproduce --out docs/reproduction.md

clean:
	rm -rf $(VENV) out .pytest_cache .hypothesis
