# The checks `make test` runs, on each commit: `pip install pre-commit && pre-commit install`.
# Local hooks on purpose: they run the tools the project pins (.venv from pyproject.toml,
# frontend/node_modules from frontend/package-lock.json), so a hook never disagrees with CI.
# Run `make install-test` and `npm --prefix frontend ci` first.
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check
        entry: .venv/bin/ruff check --force-exclude
        language: system
        types: [python]
      - id: ruff-format
        name: ruff format
        entry: .venv/bin/ruff format --force-exclude --check
        language: system
        types: [python]
      - id: mypy
        name: mypy (backseat, backend, worker)
        entry: .venv/bin/mypy
        language: system
        types: [python]
        pass_filenames: false
      - id: eslint
        name: eslint
        entry: npm --prefix frontend run --silent lint
        language: system
        files: ^frontend/.*\.(ts|tsx|js)$
        pass_filenames: false
      - id: prettier
        name: prettier
        entry: frontend/node_modules/.bin/prettier --check --ignore-unknown
        language: system
        files: ^frontend/
        exclude: ^frontend/(src/api/schema\.d\.ts|src/api/openapi\.json|package-lock\.json|dist/.*)$
      - id: openapi-types
        name: frontend API types match the backend's OpenAPI
        entry: .venv/bin/pytest -q -p no:cacheprovider tests/backend/test_openapi.py tests/backend/test_schema_types.py
        language: system
        files: ^(backend/|frontend/src/api/)
        pass_filenames: false
