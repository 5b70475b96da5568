site_name: ehl-jax
site_description: A differentiable JAX simulator of soft elastohydrodynamic impact, built to design tip shapes
docs_dir: docs
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
  palette:
    - scheme: default

nav:
  - Home: index.md
  - Getting started: getting_started.md
  - Tasks:
      - Simulate my measured tip: tasks/measured_tip.md
      - Design under a pressure cap: tasks/pressure_cap.md
      - Map restitution over speed: tasks/restitution.md
      - Run a sweep on a cluster: tasks/cluster_sweep.md
      - Calibrate a scene from a measured film: tasks/calibrate.md
  - Guide: guide.md
  - Model: model.md
  - Validation: validation.md
  - Benchmarks: benchmarks.md
  - Reproducing the paper: reproduction.md
  - Shape design: design.md
  - Design demonstrations:
      - "P1: least bubble under a pressure cap": design_p1.md
      - "P2: contact area at a roughness": design_p2.md
      - "P3: robust over the approach speed": design_p3.md
  - Bounce and restitution: bounce.md
  - Distributed sweeps: distributed.md
  - Code map: code.md
  - API reference: api.md

exclude_docs: |
  hooks/

not_in_nav: |
  reproduce/report.md

hooks:
  - docs/hooks/benchmark_figures.py

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_signature_annotations: true
            separate_signature: true
            members_order: source
            heading_level: 3

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.inlinehilite

extra_javascript:
  - javascripts/mathjax.js
  - https://unpkg.com/mathjax@3/es5/tex-mml-chtml.js

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
