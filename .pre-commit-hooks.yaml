# Hooks for https://pre-commit.com: other repositories that keep `.mech` files use them with
#
#   repos:
#     - repo: <this repository's URL>
#       rev: <a tag or commit>
#       hooks:
#         - id: mechc-fmt        # or mechc-fmt-check, to fail without rewriting
#         - id: mechc-check
#
# See docs/workflow.md.
- id: mechc-fmt
  name: mechc fmt
  description: Rewrite .mech files in mechc's canonical layout (comments kept).
  entry: mechc fmt
  language: python
  files: \.mech$
- id: mechc-fmt-check
  name: mechc fmt --check
  description: Fail, listing them, when .mech files are not in mechc's canonical layout.
  entry: mechc fmt --check
  language: python
  files: \.mech$
- id: mechc-check
  name: mechc check
  description: Check .mech files; fail on any error (warnings are printed, not fatal); imports may read the whole repository (--root .).
  entry: mechc check --root .
  language: python
  files: \.mech$
