site_name: torchreal
site_description: Realization of nonlinear structural parameters by neural-network pattern classification, in PyTorch with MuJoCo simulations.
docs_dir: docs
strict: true
hooks:
  - docs/_hooks.py
exclude_docs: |
  _build/
  *.py
  results/*.json
theme:
  name: material
  features:
    - content.code.copy
    - navigation.sections
markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.highlight
  - pymdownx.superfences
extra_javascript:
  - javascripts/mathjax.js
  - https://unpkg.com/mathjax@3/es5/tex-mml-chtml.js
plugins:
  - search
  - mkdocs-jupyter:
      execute: false
      include: ["notebooks/*.ipynb"]
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            show_source: false
            members_order: source
            show_root_heading: false
            show_if_no_docstring: true
            extensions:
              - docs/_griffe_rst.py:RestructuredTextRoles
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - The method: method.md
  - Your own structure: own-structure.md
  - Realize and refine: realize-and-refine.md
  - Scale-out: scale-out.md
  - Reproducing the paper: reproduction.md
  - Benchmarks: benchmarks.md
  - Notebooks:
      - Reproduce the paper: notebooks/01_reproduce_the_paper.ipynb
      - Embed and export: notebooks/02_embed_and_export.ipynb
      - Your own structure: notebooks/03_your_own_structure.ipynb
  - API conventions: api-conventions.md
  - API reference:
      - torchreal: api/index.md
      - torchreal.sim: api/sim.md
      - torchreal.patterns: api/patterns.md
      - torchreal.data: api/data.md
      - torchreal.features: api/features.md
      - torchreal.nn: api/nn.md
      - torchreal.optim: api/optim.md
      - torchreal.model: api/model.md
      - torchreal.evaluation: api/evaluation.md
      - torchreal.training: api/training.md
      - torchreal.inference: api/inference.md
      - torchreal.lightning: api/lightning.md
