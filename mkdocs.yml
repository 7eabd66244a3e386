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
  # The lecture's notebooks: docs/hooks.py runs examples/notebooks/*.py into docs/notebooks/*.ipynb
  # (outputs kept, only when a notebook or bellkit changed); mkdocs-jupyter renders them as they are.
  - mkdocs-jupyter:
      include: ["notebooks/*.ipynb"]
      execute: false
      include_source: true
      ignore_h1_titles: true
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
      - POMDPs (a hidden state): pomdp.md
      - DQN: dqn.md
      - Sweeps and statistics: sweeps.md
  - Notebooks (the lecture, run):
      - About the notebooks: notebooks.md
      - 1. Bandits: notebooks/01-bandits.ipynb
      - 2. The robot on a line: notebooks/02-robot-line.ipynb
      - 3. Estimating T and R: notebooks/03-estimation.ipynb
      - 4. Q-learning: notebooks/04-q-learning.ipynb
      - 5. DQN on CartPole: notebooks/05-dqn-cartpole.ipynb
      - 6. Sweeps and statistics: notebooks/06-sweeps.ipynb
      - 7. Exploration in MDPs: notebooks/07-exploration.ipynb
      - 8. Off-policy evaluation: notebooks/08-ope.ipynb
      - 9. POMDPs: notebooks/09-pomdp.ipynb
  - bellkit view (the lecture in the browser): view.md
  - Errors and output: errors-and-output.md
  - File formats: file-formats.md
  - How bellkit compares: compare.md
  - Architecture: architecture.md
  - Development (the lock, the suite): development.md
  - Errata of the lecture notes: lecture-errata.md
  - API reference:
      - bellkit.mdp: reference/mdp.md
      - bellkit.planning: reference/planning.md
      - bellkit.estimation: reference/estimation.md
      - bellkit.exploration: reference/exploration.md
      - bellkit.tabular: reference/tabular.md
      - bellkit.bandits: reference/bandits.md
      - bellkit.ope: reference/ope.md
      - bellkit.pomdp: reference/pomdp.md
      - bellkit.deep: reference/deep.md
      - bellkit.experiments: reference/experiments.md
