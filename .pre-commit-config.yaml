# pre-commit install  ->  the same checks as CI's .ci/run, before each commit.
repos:
  - repo: https://github.com/astral-sh/ruff-pre-commit
    rev: v0.8.6
    hooks:
      - id: ruff
      - id: ruff-format
  - repo: local
    hooks:
      - id: mypy
        name: mypy (crawler_gym/)
        entry: mypy
        language: system
        types: [python]
        pass_filenames: false
