# Two commands for a fresh machine: `make run` and `make test`. Both bootstrap .venv from the lock.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
LOCK := requirements/dev.lock
RUNTIME_LOCK := requirements/runtime.lock
# uv resolves the lock (`make lock`); installing needs only pip and the lock's hashes.
UV_VERSION := 0.13.15
TOOLS := .venv-tools
UV := $(TOOLS)/bin/uv
COMPILE = $(UV) pip compile --quiet --generate-hashes --python-version 3.11 \
	--python-platform x86_64-manylinux_2_28 $(if $(KEEP),,--upgrade)
# The lowest manifold3d pyproject.toml admits, for `make test-lowest`.
MANIFOLD3D_LOWEST = $(shell sed -n 's/.*"manifold3d>=\([0-9.]*\).*/\1/p' pyproject.toml)

.PHONY: run test test-slow test-latest test-lowest lint typecheck bench clean openapi lock ui

$(STAMP): $(LOCK) pyproject.toml setup.py worker/repair/topology/_kernels.c
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --require-hashes --no-deps -r $(LOCK)
	$(BIN)/pip install --quiet --no-deps --no-build-isolation -e .
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/printprep serve --host 127.0.0.1 --port 8000

lint: $(STAMP)
	$(BIN)/ruff check app worker tests bench

typecheck: $(STAMP)
	$(BIN)/mypy

test: $(STAMP) lint typecheck
	$(BIN)/pytest -q -x -m "not slow" --durations=10

test-slow: $(STAMP)
	$(BIN)/pytest -q -m slow

# The newest releases pyproject.toml's ranges allow, no lock: a release that breaks us shows here first.
test-latest:
	$(PYTHON) -m venv --clear .venv-latest
	.venv-latest/bin/pip install --quiet --upgrade --upgrade-strategy eager -e '.[dev]'
	.venv-latest/bin/pip freeze --exclude-editable | grep -iE '^(manifold3d|numpy|scipy|trimesh|fastapi|pydantic|huey|sqlalchemy)=='
	PRINTPREP_UNLOCKED=1 .venv-latest/bin/pytest -q -x -m "not slow" -p no:cacheprovider

# The lock with the lowest manifold3d the range admits: our status mapping holds for 3.x too.
test-lowest: $(STAMP)
	$(PYTHON) -m venv --clear .venv-lowest
	.venv-lowest/bin/pip install --quiet --require-hashes --no-deps -r $(LOCK)
	.venv-lowest/bin/pip install --quiet --no-deps 'manifold3d==$(MANIFOLD3D_LOWEST)'
	.venv-lowest/bin/pip install --quiet --no-deps --no-build-isolation -e .
	.venv-lowest/bin/python -c 'import importlib.metadata as m; print("manifold3d", m.version("manifold3d"))'
	PRINTPREP_UNLOCKED=1 .venv-lowest/bin/pytest -q -p no:cacheprovider tests/repair/test_verify.py tests/repair/test_pipeline.py

# Rewrite the locks: the newest versions the ranges allow (`make lock KEEP=1` keeps the current
# pins and only adds what is new). Commit the result with the versions that moved.
lock: $(UV)
	$(COMPILE) pyproject.toml requirements/build.in --extra dev -o $(LOCK)
	$(COMPILE) pyproject.toml requirements/build.in -c $(LOCK) -o $(RUNTIME_LOCK)

$(UV):
	$(PYTHON) -m venv $(TOOLS)
	$(TOOLS)/bin/pip install --quiet 'uv==$(UV_VERSION)'

# The dashboard (/ui): three.js and vite from the npm registry at ui/package-lock.json's versions,
# built into ui/dist, which the API serves. Needs Node.js >= 20.19 and npm; the service runs without it.
ui:
	cd ui && npm ci --no-audit --no-fund && npm run build

openapi: $(STAMP)
	$(BIN)/python -m app.main > openapi.yaml

bench: $(STAMP)
	$(BIN)/pip install --quiet -e '.[bench]'
	$(BIN)/python bench/run_all.py

clean:
	rm -rf $(VENV) .venv-latest .venv-lowest $(TOOLS) .pytest_cache .mypy_cache .ruff_cache ui/dist ui/node_modules
