# The checks of .ci/run before each commit. Enable once per clone, in the environment that has
# the lint extra:  pip install -e ".[test,lint]" && pre-commit install
# (run all by hand: pre-commit run --all-files). The hooks are local and use the installed
# ruff and mypy (pinned in pyproject.toml), so pre-commit downloads nothing.
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check
        entry: ruff check --force-exclude
        language: system
        types_or: [python, pyi]
      - id: ruff-format
        name: ruff format
        entry: ruff format --check --force-exclude
        language: system
        types_or: [python, pyi]
      - id: mypy
        name: mypy
        entry: mypy
        language: system
        types_or: [python, pyi]
        pass_filenames: false  # the whole of src, as configured in pyproject.toml
