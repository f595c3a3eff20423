site_name: skatesim
site_description: Train a skating quadruped in task space or joint space, in MuJoCo, PyBullet or MuJoCo Warp
docs_dir: docs
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy

markdown_extensions:
  - tables
  - admonition
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true

plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          options:
            # backends/, robots/, terrain/ install as skatesim.* (pyproject's package-dir)
            extensions:
              - scripts/griffe_package_dir.py:PackageDir
            docstring_style: google
            # the docstrings name parameters in prose; type hints carry the types
            docstring_options:
              warn_missing_types: false
              warn_unknown_params: false
            show_source: false
            show_root_heading: true
            members_order: source
            heading_level: 2

# The results folder is a record of full-size runs (generated reports, per-experiment
# scripts and tables); the site shows its figures and links to it, it does not build its pages.
exclude_docs: |
  results-2026-12-14/**/*.md
  results-2026-12-14/**/*.py
  results-2026-12-22-transfer/**/*.md

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Systems, tasks and the paper's set-up: systems-and-tasks.md
  - Training and configs: training.md
  - Recipes: recipes.md
  - Cross-engine evaluation and sweeps: evaluation.md
  - On a cluster (Ray): cluster.md
  - The GPU engine: gpu.md
  - Shipped policies: pretrained.md
  - The reproduction and its results: reproduction.md
  - What is safe: safety.md
  - Architecture: architecture.md
  - Benchmarks: benchmarks.md
  - Experiment log: experiment-log.md
  - Command reference: commands.md
  - Python API: python-api.md
  - API reference:
      - Environments: reference/envs.md
      - Inverse kinematics: reference/ik.md
      - Backends: reference/backends.md
      - Terrain: reference/terrain.md
      - Robots and the description: reference/robots.md
      - Shipped policies: reference/pretrained.md
      - Training: reference/train.md
      - Input checks: reference/validation.md
