PY ?= .venv/bin/python

.PHONY: install run test slow lint type bench

install:
	python3 -m venv .venv && $(PY) -m pip install -c constraints.txt -e ".[dev]"

run:
	$(PY) -m ind_sb3.run

test:
	$(PY) -m pytest

slow:
	$(PY) -m pytest -m slow

lint:
	$(PY) -m ruff check ind_sb3 tests benchmarks
	$(PY) -m ruff format --check ind_sb3 tests benchmarks

type:
	$(PY) -m mypy

bench:
	$(PY) -m benchmarks
