# The documentation site: pip install -e '.[docs]'; python scripts/gen_docs.py; mkdocs build --strict
# (or zensical build --strict: Material for MkDocs reaches end of life in May 2027, and zensical,
# its makers' successor, builds this same file). Keep to what both build: no mkdocs-only plugins;
# the reference pages are written by scripts/gen_docs.py before the build.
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
  - pymdownx.superfences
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
  - Developing pbrl: developing.md
validation:  # strict builds fail on any of these
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
