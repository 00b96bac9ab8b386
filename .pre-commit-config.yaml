# pre-commit (https://pre-commit.com): `pip install pre-commit && pre-commit install` once per clone;
# then every commit runs the checks .ci/run runs before the tests. Local hooks: they use the ruff
# and mypy of the environment `pip install -e '.[test]'` made (same versions as CI, no download).
repos:
  - repo: local
    hooks:
      - id: ruff
        name: ruff check
        entry: ruff check --force-exclude
        language: system
        types_or: [python, pyi]
        require_serial: true
      - id: mypy
        name: mypy arcnav
        entry: mypy
        language: system
        pass_filenames: false   # the configured package (pyproject [tool.mypy] files), whole
        types_or: [python, pyi]
        require_serial: true
