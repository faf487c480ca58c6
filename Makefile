# Set-up is part of each target: a fresh clone needs only `make demo` or `make test`.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test lint eval bench clean ros1-reader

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

test: $(STAMP) lint ros1-reader
	$(BIN)/pytest -q

# Debian's python3-rosbag (the original ROS 1 reader) checks that our ROS 1 bags open in ROS 1;
# its test is skipped, with the reason, where it cannot be installed
ros1-reader:
	@/usr/bin/python3 -c 'import rosbag' 2>/dev/null \
		|| (command -v apt-get >/dev/null && [ "$$(id -u)" = 0 ] \
			&& (apt-get install -y -q python3-rosbag >/dev/null \
				|| (apt-get update -q >/dev/null && apt-get install -y -q python3-rosbag >/dev/null))) \
		|| echo "note: python3-rosbag not installed; its test will be skipped"

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

eval: $(STAMP)
	$(BIN)/socialnav eval

bench: $(STAMP)
	$(BIN)/python scripts/bench_costmap.py

clean:
	rm -rf $(VENV) out
