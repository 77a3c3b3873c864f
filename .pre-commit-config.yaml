# Local hooks: the checks of `make lint` but its module-size line, run with the project's own .venv (make install).
# pre-commit itself is not a project dependency: install it where you like, then `pre-commit install`.
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check
        entry: .venv/bin/ruff check addressee tests benchmarks docs train.py
        language: system
        pass_filenames: false
        types_or: [python, toml]
      - id: ruff-format
        name: ruff format --check
        entry: .venv/bin/ruff format --check addressee tests benchmarks docs train.py
        language: system
        pass_filenames: false
        types_or: [python, toml]
      - id: import-linter
        name: layer contract (import-linter)
        entry: .venv/bin/lint-imports
        language: system
        pass_filenames: false
        types_or: [python, toml]
      - id: mypy
        name: mypy
        entry: .venv/bin/mypy
        language: system
        pass_filenames: false
        types_or: [python, toml]
