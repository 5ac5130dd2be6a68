PY ?= .venv/bin/python

.PHONY: install run test expensive slow ci lint type bench

install:
	python3 -m venv .venv && $(PY) -m pip install -c constraints.txt -e ".[dev]"

run:
	$(PY) -m ind_sb3.run

test:
	$(PY) -m pytest -n 2

# The tests the default command leaves out (README: slow, expensive, ray, postgres).
expensive:
	$(PY) -m pytest -m "slow or expensive or ray or postgres"

slow:
	$(PY) -m pytest -m slow

ci: lint type test expensive

lint:
	$(PY) -m ruff check ind_sb3 tests benchmarks
	$(PY) -m ruff format --check ind_sb3 tests benchmarks

type:
	$(PY) -m mypy

bench:
	$(PY) -m benchmarks
