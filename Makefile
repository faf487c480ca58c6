# Set-up is part of each target: a fresh clone needs only `make demo` or `make test`.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test lint eval bench clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	# the CPU build of torch lies in this machine's wheel store; elsewhere pip takes it from PyPI
	$(BIN)/pip install --quiet 'torch==2.13.0' || $(BIN)/pip install --quiet 'torch>=2.4'
	$(BIN)/pip install --quiet -e '.[dev]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/socialnav demo --out out/demo

test: $(STAMP) lint
	$(BIN)/pytest -q

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

eval: $(STAMP)
	$(BIN)/socialnav eval

bench: $(STAMP)
	$(BIN)/python scripts/bench_costmap.py

clean:
	rm -rf $(VENV) out
