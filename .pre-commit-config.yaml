# pre-commit (https://pre-commit.com) for this repository itself: the same lint, type check
# and layout check as .ci/run, with the tools the `test` extra installs
# (`python3 -m pip install -e '.[test]' pre-commit && pre-commit install`).
# The hooks that *other* repositories use on their .mech files are in .pre-commit-hooks.yaml.
repos:
  - repo: local
    hooks:
      - id: ruff
        name: ruff check
        entry: python3 -m ruff check --force-exclude
        language: system
        types: [python]
      - id: mypy
        name: mypy
        entry: python3 -m mypy
        language: system
        types: [python]
        pass_filenames: false
      - id: mechc-fmt-check
        name: mechc fmt --check (examples and stdlib)
        entry: mechc fmt --check
        language: system
        files: ^(examples|stdlib)/.*\.mech$
