# The documentation site: `mkdocs build --strict` (tests/project/test_docs.py builds it)
# or `mkdocs serve`, with the docs extra installed (pip install -c constraints.txt -e '.[docs]').
site_name: semiactive-ftc
site_description: >-
  FMI 2.0 co-simulation components for the LPV fault-tolerant semi-active suspension of
  Nguyen, Sename and Dugard (2015)
docs_dir: docs
site_dir: site
theme:
  name: mkdocs
  navigation_depth: 3
markdown_extensions:
  - toc:
      permalink: true
  - tables
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - User guide:
      - Running: running.md
      - The master: master.md
      - Sweeps: sweeps.md
  - Results:
      - Results and validation: results.md
      - FTC law on the envelope (every row): controller_envelope.md
      - Independent roads and declared sensors (every check): fidelity_envelope.md
      - Baselines: baselines.md
      - Benchmark (every metric): benchmark.md
  - FMUs and hosts:
      - The FMUs: models.md
      - Interfaces (generated): interfaces.md
      - Using the FMUs in other tools: fmus.md
      - Portable FMUs: portable.md
      - Third-party tools: tools.md
  - Design:
      - Synthesis, FTC law, deviations: design.md
      - Performance: performance.md
      - Development: development.md
