# pre-commit (pip install pre-commit; pre-commit install): ruff and mypy as .ci/run runs them,
# from the project's own environment (make install), so that their versions are those of
# constraints.txt; and a few file hygiene hooks.
repos:
  - repo: local
    hooks:
      - id: ruff
        name: ruff check (src/)
        entry: .venv/bin/ruff check
        language: system
        types: [python]
        files: ^src/
      - id: ruff-format
        name: ruff format (src/)
        entry: .venv/bin/ruff format
        language: system
        types: [python]
        files: ^src/
      - id: mypy
        name: mypy (src/)
        entry: .venv/bin/mypy
        language: system
        types: [python]
        files: ^src/
        pass_filenames: false
  - repo: https://github.com/pre-commit/pre-commit-hooks
    rev: v5.0.0
    hooks:
      - id: trailing-whitespace
        exclude: \.(csv|vtlm)$
      - id: end-of-file-fixer
        exclude: \.(csv|vtlm)$
      - id: check-toml
      - id: check-yaml
      - id: check-added-large-files
        args: [--maxkb=2000]
