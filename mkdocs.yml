# The documentation site: pip install -e '.[docs]'; python scripts/gen_docs.py; mkdocs build --strict
# (or zensical build --strict: Material for MkDocs reaches end of life in May 2027, and zensical,
# its makers' successor, builds this same file). Keep to what both build: no mkdocs-only plugins;
# the configuration and log reference pages are written by scripts/gen_docs.py before the build;
# the API reference (docs/reference/api/) is rendered from the docstrings by mkdocstrings, which
# zensical 0.1.1 runs itself (checked: both builds render the same `::: module` pages, strict).
site_name: pbrl
site_description: Evolutionary preference-based RL for partially observable environments
site_dir: site
docs_dir: docs
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
  - pymdownx.superfences:
      custom_fences:  # mermaid diagrams (docs/developing.md), drawn by the theme
        - name: mermaid
          class: mermaid
          format: !!python/name:pymdownx.superfences.fence_code_format
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]  # the repository root: analysis/ and pbrl/ import from here
          options:
            docstring_style: null  # the docstrings are plain prose and aligned tables, not Google/NumPy sections
            show_root_heading: true
            show_root_full_path: true
            show_source: false
            members_order: source
            filters: ["!^_"]
            heading_level: 2
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - The method as implemented: method.md
  - Teachers, queries and budgets: feedback.md
  - Gymnasium tasks: gym.md
  - Analysis and figures: analysis.md
  - Saved policies, evaluation, live view: outputs.md
  - Labelling by hand: labelling.md
  - Sweeps and clusters: sweeps.md
  - Faults and resume: faults.md
  - Speed: speed.md
  - Results: results.md
  - The log format: log-format.md
  - Reference:
      - Configuration: reference/config.md
      - Log records: reference/log.md
      - API:
          - reference/api/index.md
          - "Tables: log → tables": reference/api/tables.md
          - "Metrics: tables → numbers": reference/api/metrics.md
          - "Figures: metrics → figures": reference/api/figures.md
          - "The report": reference/api/report.md
          - "The other commands": reference/api/commands.md
          - "The log reader": reference/api/log-reader.md
  - Developing pbrl: developing.md
validation:  # strict builds fail on any of these
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
