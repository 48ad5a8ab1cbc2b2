PY ?= python3

.PHONY: install dev test lint format typecheck bench example ci clean models

install:
	$(PY) -m pip install -e .

dev:
	$(PY) -m pip install -e '.[dev]'

test:
	$(PY) -m pytest -q

# real trained networks for tests/perception/test_real_network.py (into .cache/, git-ignored)
models:
	PYTHON=$(PY) bash scripts/fetch_test_models.sh

lint:
	ruff check src tests benchmarks
	ruff format --check src tests benchmarks

format:
	ruff format src tests benchmarks
	ruff check --fix src tests benchmarks

typecheck:
	mypy

bench:
	$(PY) benchmarks/bench_estimation.py
	$(PY) benchmarks/bench_manager.py

example:
	artmap example

ci:
	bash .ci/run

clean:
	rm -rf build dist *.egg-info .pytest_cache .ruff_cache .mypy_cache artmap-example
