# Two commands for a new user: `make run` and `make test`.
# Both build .venv from pyproject.toml when it is missing or older than pyproject.toml.
PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test lint typecheck unit browser pdftools bench clean

$(STAMP): pyproject.toml
	@command -v $(PYTHON) >/dev/null || { echo "need $(PYTHON) on PATH"; exit 1; }
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	@touch $(STAMP)

run: $(STAMP)
	$(BIN)/python -m app

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

# Strict (pyproject's [tool.mypy]) on the engine and the console alike.
typecheck: $(STAMP)
	$(BIN)/mypy --strict cdpr_core app

# The browser tests drive Debian's Chromium; install it when it is missing (needs root).
browser:
	@command -v chromium >/dev/null || { apt-get update -qq && apt-get install -y -qq chromium; }

# The PDF report's tests render it with poppler (pdftoppm, pdftotext); its text is DejaVu.
pdftools:
	@command -v pdftoppm >/dev/null && [ -f /usr/share/fonts/truetype/dejavu/DejaVuSans.ttf ] || \
	  { apt-get update -qq && apt-get install -y -qq poppler-utils fonts-dejavu-core; }

unit: $(STAMP) browser pdftools
	$(BIN)/python -m pytest

test: lint typecheck unit

bench: $(STAMP)
	$(BIN)/python bench/bench_planner.py

# The profile kinds beside toppra and ruckig (the bench extra); prints docs/profiles.md's table.
.PHONY: bench-profiles
bench-profiles: $(STAMP)
	$(BIN)/python -m pip install --quiet -e '.[bench]'
	$(BIN)/python bench/bench_profiles.py

clean:
	rm -rf $(VENV) .pytest_cache .mypy_cache .ruff_cache .hypothesis
