# Set-up is part of each target: a fresh clone needs only `make demo` or `make test`.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test lint eval bench clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	# torch + torchvision (needed by ultralytics) lie in this machine's wheel store; elsewhere
	# pip takes them from PyPI
	$(BIN)/pip install --quiet 'torch==2.14.1' 'torchvision==0.29.1' \
		|| $(BIN)/pip install --quiet 'torch>=2.4' 'torchvision>=0.19'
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
