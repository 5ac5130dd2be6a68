# The documentation site: python -m mkdocs build --strict (into site/), or python -m mkdocs serve to browse it.
# The board pages (docs/boards/) hold blocks that python -m ind_sb3.leaderboard --readme rewrites from the boards;
# docs/leaderboards links to the repository's leaderboards/ folder, so that the pages show the boards' figures.
site_name: ind_sb3
site_description: Independent Stable-Baselines3 learners, one per vehicle, on highway-env
docs_dir: docs
site_dir: site
# docs/_ext/ holds the API reference's Griffe extension, not pages.
exclude_docs: |
  /_ext/
theme:
  name: readthedocs
  navigation_depth: 3
markdown_extensions:
  - toc:
      permalink: true
  - tables
  - fenced_code
  - admonition
# The API reference (docs/api.md) is generated at build time from the package's docstrings (mkdocstrings, read
# statically by Griffe: nothing is imported); docs/_ext/rest_docstrings.py turns their reST roles into links.
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: sphinx
            extensions:
              - docs/_ext/rest_docstrings.py:RestDocstrings
            filters: ["!^_"]
            show_source: false
            show_if_no_docstring: true
            show_attribute_values: false
            members_order: source
            separate_signature: true
            show_signature_annotations: true
            summary:
              attributes: true
              classes: true
              functions: true
              modules: false
            heading_level: 2
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
nav:
  - Home: index.md
  - Getting started:
      - Installation and tests: install.md
      - Commands and Python API: commands.md
      - API reference: api.md
      - Training: training.md
  - Runs:
      - The run folder: run-folder.md
      - Resume after a kill: resume.md
  - The environment:
      - Scenarios: scenarios.md
      - Semantics: semantics.md
  - Evaluating:
      - Evaluation, replay and baselines: evaluation.md
      - Cross-play and mixed autonomy: crossplay.md
  - Benchmarks:
      - Benchmarks and leaderboards: benchmarks.md
      - Rules behind a row: rules.md
      - Reproducing a row: reproduce.md
      - Board files and generated tables: board-files.md
      - Zoo of trained agents, marl-eval export: zoo.md
  - Boards:
      - All boards: boards/index.md
      - Paper setup: boards/paper.md
      - Light traffic: boards/light_traffic.md
      - Intersection: boards/intersection.md
      - Merge: boards/merge.md
      - Roundabout: boards/roundabout.md
      - Racetrack: boards/racetrack.md
      - Racetrack, continuous steering: boards/racetrack_continuous.md
  - Tuning:
      - Tuning with Optuna: tuning.md
      - Many machines (Ray): ray.md
  - Performance: performance.md
  - Developing:
      - Layout: layout.md
      - Adding a metric: adding-a-metric.md
      - Adding a scenario: adding-a-scenario.md
      - Adding an algorithm: adding-an-algorithm.md
