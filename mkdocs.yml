site_name: nnpolicy
site_description: Nearest-neighbour policies (NN-1, NN-2) and the sparse continuous-control tasks they are measured on
docs_dir: docs
site_dir: build/site
strict: true
hooks:
  - scripts/docs_hooks.py
exclude_docs: |
  /results/paper/runs/
  /results/ablations/runs/
  /results/beyond/runs/
  /results/recommended/selection/runs/
  /results/recommended/confirmation/runs/
  /results/probe/*/runs/
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
nav:
  - Home: index.md
  - Installing and testing: install.md
  - Tasks: tasks.md
  - Policies: policies.md
  - Command line: cli.md
  - Run folders: run-folders.md
  - Datasets (Minari): datasets.md
  - Probing a task: probe.md
  - Reproducing the paper: reproducing.md
  - Results: results.md
  - Statistics: statistics.md
  - The full report: results/paper/report.md
  - The ablation study: results/ablations/ablations.md
  - Beyond the paper: results/beyond/report.md
  - "Recommended presets: the protocol": results/recommended/protocol.md
  - "Recommended presets: the selection": results/recommended/selection/report.md
  - "Recommended presets: the confirmation": results/recommended/confirmation/report.md
  - Exploration before learning: results/exploration.md
  - Difficulty cards of benchmark tasks: results/probe/suite.md
  - Published returns of parametric agents: results/probe/published-returns.md
  - Speed: speed.md
  - API:
      - nnpolicy.policies: api/policies.md
      - nnpolicy.envs: api/envs.md
      - nnpolicy.index: api/index.md
      - nnpolicy.rollout: api/rollout.md
      - nnpolicy.experiments: api/experiments.md
      - nnpolicy.analysis: api/analysis.md
      - nnpolicy.probe: api/probe.md
      - the top-level modules: api/toplevel.md
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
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
            show_root_full_path: true
            members_order: source
            merge_init_into_class: true
            show_signature_annotations: true
            separate_signature: true
            filters: ["!^_"]
