# The checks of `make lint` before every commit. Set up once with `make install` and
# `.venv/bin/pre-commit install`; the hooks run the linters pinned in the .venv.
repos:
  - repo: local
    hooks:
      - id: ruff
        name: ruff check
        entry: .venv/bin/ruff check
        language: system
        types: [python]
        files: ^(src|tests|benchmarks)/
      - id: mypy
        name: mypy (the files of pyproject.toml's [tool.mypy])
        entry: .venv/bin/mypy
        language: system
        types: [python]
        files: ^src/
        pass_filenames: false
