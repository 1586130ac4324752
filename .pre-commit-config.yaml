# `pre-commit install` once (pre-commit comes with the test extra); then every commit runs the
# checks of scripts/check.sh with the tools of the project's environment (.venv), the versions
# pyproject.toml pins, so a commit is checked exactly as CI checks it.
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check
        entry: .venv/bin/ruff check --force-exclude
        language: system
        types: [python]
      - id: ruff-format
        name: ruff format --check
        entry: .venv/bin/ruff format --check --force-exclude
        language: system
        types: [python]
      - id: mypy
        name: mypy (the packages, as configured)
        entry: .venv/bin/mypy
        language: system
        pass_filenames: false
        types: [python]
