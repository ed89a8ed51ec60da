# The two commands a user needs:  make run   and   make test
# Everything else here is what they are made of. Re-running is safe and fast:
# each step is redone only when its inputs changed.

SHELL := /bin/bash
VENV ?= .venv
PY := $(VENV)/bin/python
PIP := PIP_ROOT_USER_ACTION=ignore $(PY) -m pip --disable-pip-version-check
PYTHON ?= python3.11
# Which torch build: the default takes the CPU wheel this project is developed on.
# For a CUDA or CPU-only build from PyTorch's own wheel index, pass its URL:
#   make run TORCH_INDEX_URL=<PyTorch wheel index for your CUDA version>
TORCH_SPEC ?= torch==2.13.0
TORCH_INDEX_URL ?=
TORCH_ARGS := $(if $(TORCH_INDEX_URL),--index-url $(TORCH_INDEX_URL),)
FRONTEND_SRC := $(shell find frontend/src frontend/index.html frontend/vite.config.ts frontend/tsconfig.json -type f 2>/dev/null)
HOST ?= 127.0.0.1
PORT ?= 8000
# make run VERBOSE=1 shows every process's log on the console (default: var/log/<name>.log)
VERBOSE ?=

.PHONY: run test smoke-runtime bench lint lint-python lint-frontend format typecheck pytest frontend install install-test chromium clean help

help:
	@echo "make run   - install, migrate, seed the demo and start the service on http://$(HOST):$(PORT)"
	@echo "make test  - install test tools, lint, type-check and run every test"
	@echo "make bench - run every benchmark in bench/ and collect the figures in bench/results/"
	@echo "make format - reformat the Python (ruff) and TypeScript (prettier) sources"

# Quiet: one line per step that does something, one per process started, the URL and (the
# first time) the admin password.
run: install frontend
	@$(VENV)/bin/backseat setup
	@$(VENV)/bin/backseat serve --host $(HOST) --port $(PORT) $(if $(VERBOSE),--verbose,)

# Two pytest workers: most tests wait on a database, a worker process or a browser, so two
# overlap well on 2 cores (see tests/conftest.py for the tests kept one at a time).
PYTEST_ARGS ?= -n 2 --dist loadgroup

test: install-test frontend chromium lint typecheck
	cd frontend && npm test --silent
	$(VENV)/bin/pytest $(PYTEST_ARGS)

# The production path with exactly `make install`'s packages (a fresh venv, no test extras):
# `backseat serve` on PostgreSQL + Redis and one smoke job to the leaderboard (.ci/run's second step).
smoke-runtime:
	$(PYTHON) .ci/runtime-smoke.py

# Throughput benchmarks (simulator, training, ingest, ...) into bench/results/. The paper's
# comparison has its own modes: .venv/bin/python bench/reproduce.py --standard (see docs/benchmarks.md).
bench: install-test
	$(PY) bench/run_all.py $(BENCH_ARGS)

install: $(VENV)/.installed
install-test: $(VENV)/.installed-test

$(PY):
	@$(PYTHON) -m venv $(VENV)
	@$(PIP) install --quiet --upgrade pip

# torch first, so the range in pyproject.toml is already satisfied and pip never
# reaches for another (multi-GB CUDA) build on its own.
$(VENV)/.torch: | $(PY)
	@echo "installing $(TORCH_SPEC) into $(VENV)"
	@$(PIP) install --quiet $(TORCH_ARGS) "$(TORCH_SPEC)"
	@touch $@

# Two distributions from this one checkout: the core, backseat (`pip install .`: backseat/
# alone), and the service, backseat-server (server/pyproject.toml: backend/ and worker/, whose
# entry point adds `serve`, `setup`, ... to the CLI), which the server extra requires. Editable:
# the service reads alembic.ini, migrations/ and frontend/dist from the checkout.
$(VENV)/.installed: pyproject.toml server/pyproject.toml $(VENV)/.torch
	@echo "installing backseat[server] and backseat-server (server/) into $(VENV)"
	@$(PIP) install --quiet -e ".[server]" -e ./server
	@touch $@

$(VENV)/.installed-test: pyproject.toml server/pyproject.toml $(VENV)/.installed
	$(PIP) install --quiet -e ".[server,test]" -e ./server
	@touch $@

frontend: frontend/dist/index.html

frontend/node_modules/.installed: frontend/package.json frontend/package-lock.json
	@echo "installing the frontend's packages"
	@cd frontend && npm ci --no-audit --no-fund --loglevel=error >/dev/null
	@touch $@

frontend/dist/index.html: frontend/node_modules/.installed $(FRONTEND_SRC)
	@echo "building the frontend"
	@cd frontend && npm run build --silent -- --logLevel warn

# Debian's chromium for the browser tests, when this machine can install it
# (tests that need it skip with a reason otherwise, and fail under CI=true).
chromium:
	@if [ ! -x /usr/bin/chromium ]; then \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	    (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null) \
	      || echo "could not install chromium; browser tests will skip"; \
	  else echo "chromium not installed and cannot be installed here; browser tests will skip"; fi; \
	fi

PY_DIRS := $(wildcard backseat backend worker tests bench migrations)

lint: lint-python lint-frontend

lint-python: install-test
	$(VENV)/bin/ruff check $(PY_DIRS)
	$(VENV)/bin/ruff format --check $(PY_DIRS)

# eslint's warnings do not fail; errors and unformatted files do
lint-frontend: frontend/node_modules/.installed
	cd frontend && npm run --silent lint && npm run --silent format:check

format: install-test frontend/node_modules/.installed
	$(VENV)/bin/ruff format $(PY_DIRS)
	cd frontend && npm run --silent format

typecheck: install-test
	$(VENV)/bin/mypy

clean:
	rm -rf $(VENV) frontend/node_modules frontend/dist
