# The fast checks of scripts/test.sh, run locally before each commit (they use the project venv).
repos:
  - repo: local
    hooks:
      - id: ruff
        name: ruff check
        entry: .venv/bin/ruff check --force-exclude
        language: system
        types: [python]
      - id: ruff-format
        name: ruff format
        entry: .venv/bin/ruff format --check --force-exclude
        language: system
        types: [python]
      - id: mypy
        name: mypy (package)
        entry: .venv/bin/mypy
        language: system
        pass_filenames: false
        files: ^src/
      - id: import-contracts
        name: import-linter contracts
        entry: .venv/bin/lint-imports
        language: system
        pass_filenames: false
        files: ^(src/|pyproject.toml)
