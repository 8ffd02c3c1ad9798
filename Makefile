# coopmap: `make demo` runs the main job, `make test` runs the whole test suite.
SHELL := /bin/bash
PY ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
APT_STAMP := $(VENV)/.apt
DEBS := libusb-1.0-0 libgomp1

.PHONY: venv demo test lint format bench figures clean

venv: $(STAMP)

$(APT_STAMP):
	@mkdir -p $(VENV)
	@if [ "$$(dpkg-query -W -f='$${Status}\n' $(DEBS) 2>/dev/null | grep -c 'install ok installed')" = "$(words $(DEBS))" ]; then \
		echo "Debian packages present: $(DEBS)"; \
	else \
		echo "Installing Debian packages: $(DEBS)"; \
		apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $(DEBS); \
	fi
	@touch $@

$(STAMP): pyproject.toml $(APT_STAMP)
	@test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[ros,dev]'
	@touch $@

demo: venv
	$(BIN)/coopmap demo

test: venv
	$(BIN)/python -m pytest -q

lint: venv
	$(BIN)/ruff check src tests benchmarks scripts
	$(BIN)/ruff format --check src tests benchmarks scripts
	$(BIN)/mypy

format: venv
	$(BIN)/ruff format src tests benchmarks scripts
	$(BIN)/ruff check --fix src tests benchmarks scripts

bench: venv
	for b in benchmarks/bench_*.py; do $(BIN)/python $$b; done

# The README's "Where it stands" table from the commands it names (FIGURES_ARGS=--quick: a subset)
figures: venv
	$(BIN)/python scripts/readme_figures.py --out build/figures.md $(FIGURES_ARGS)

clean:
	rm -rf $(VENV) build *.egg-info src/*.egg-info
