PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
TEST_STAMP := $(VENV)/.installed-test
BENCH_STAMP := $(VENV)/.installed-bench
# The operator station's tests drive Debian's chromium (never a browser downloaded by a tool).
CHROMIUM := /usr/bin/chromium
SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)

.PHONY: demo test quick bench lint clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

# After an install, the compiled steps of a live frame and block are compiled once (numba's cache).
WARM := $(BIN)/python -c "from dpfdi.redundancy.compiled import warm; warm()"

$(STAMP): $(BIN)/python pyproject.toml
	$(BIN)/python -m pip install --quiet -e .
	$(WARM)
	touch $@

$(TEST_STAMP): $(BIN)/python pyproject.toml
	$(BIN)/python -m pip install --quiet -e '.[test]'
	$(WARM)
	touch $@ $(STAMP)

demo: $(STAMP)
	$(BIN)/dpfdi demo

$(CHROMIUM):
	$(SUDO) apt-get update -qq
	DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq chromium chromium-driver

test: $(TEST_STAMP) $(CHROMIUM)
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/mypy src
	$(BIN)/python -m pytest -n 2 --dist worksteal

# The edit loop: ruff, then the tests not marked slow (tests/conftest.py), under 90 s.
quick: $(TEST_STAMP)
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/python -m pytest -n 2 --dist worksteal -m "not slow" --durations=10

$(BENCH_STAMP): $(BIN)/python pyproject.toml
	$(BIN)/python -m pip install --quiet -e '.[test,bench]'
	$(WARM)
	touch $@ $(TEST_STAMP) $(STAMP)

bench: $(BENCH_STAMP) $(CHROMIUM)
	@status=0; for f in benchmarks/*.py; do echo "== $$f"; $(BIN)/python $$f || status=1; done; \
	exit $$status

clean:
	rm -rf $(VENV) build *.egg-info src/*.egg-info
