site_name: lanekeep-lag
site_description: >-
  LaneKeepLag-v0: lane keeping under steering lag, with lag-compensating CBF safety filters
docs_dir: docs
# Pages only: docs/figures and docs/results are data the pages show, not pages.
exclude_docs: |
  results/
strict: true
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight

nav:
  - Getting started: index.md
  - The environment: env.md
  - The filters: filters.md
  - Every instant, gusts, rate limits, preview: guarantees.md
  - Evaluation and the paper's scenario: evaluation.md
  - PPO under a filter: ppo.md
  - Safe RL: safe_rl.md
  - Sweeps on Ray: sweeps.md
  - Curved roads: curved_roads.md
  - When the car is not the model: robustness.md
  - Lag compensation for any linear plant: linear_plants.md
  - Watching a filter at work: rendering.md
  - Benchmarks: benchmarks.md
  - The erratum to eq. (14): erratum.md
  - Architecture: architecture.md
  - API reference:
      - api/index.md
      - Parameters: api/params.md
      - Environments: api/envs.md
      - Filters: api/filters.md
      - Filter design: api/design.md
      - Roads: api/road.md
      - Evaluation: api/evaluation.md
      - Controllers: api/controllers.md
      - Training: api/ppo.md

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.inlinehilite
  - pymdownx.superfences:
      custom_fences:
        - name: mermaid
          class: mermaid
          format: !!python/name:pymdownx.superfences.fence_code_format

plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_symbol_type_heading: true
            members_order: source
            filters: ["!^_"]
            merge_init_into_class: true
            separate_signature: true
            show_signature_annotations: false
            heading_level: 2
