site_name: bellkit
site_description: Classic reinforcement learning, correct to the last digit.
docs_dir: docs
site_dir: site
strict: true
theme:
  name: material
  font: false          # system fonts: the site loads nothing from outside (works offline)
  features:
    - navigation.sections
    - content.code.copy
  palette:
    primary: indigo
hooks:
  - docs/hooks.py
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
  - pymdownx.superfences
nav:
  - Getting started: index.md
  - Tutorial (the lecture, in code): tutorial.md
  - Capabilities:
      - Planning: planning.md
      - Estimation: estimation.md
      - Exploration in MDPs: exploration.md
      - Tabular Q-learning: tabular.md
      - Bandits: bandits.md
      - Off-policy evaluation: ope.md
      - DQN: dqn.md
      - Sweeps and statistics: sweeps.md
  - bellkit view (the lecture in the browser): view.md
  - Errors and output: errors-and-output.md
  - File formats: file-formats.md
  - How bellkit compares: compare.md
  - Architecture: architecture.md
  - Errata of the lecture notes: lecture-errata.md
  - API reference:
      - bellkit.mdp: reference/mdp.md
      - bellkit.planning: reference/planning.md
      - bellkit.estimation: reference/estimation.md
      - bellkit.exploration: reference/exploration.md
      - bellkit.tabular: reference/tabular.md
      - bellkit.bandits: reference/bandits.md
      - bellkit.deep: reference/deep.md
      - bellkit.experiments: reference/experiments.md
