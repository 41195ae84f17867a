# The documentation site: `make docs` builds it into site/ with --strict (a broken link, a
# missing reference or a docstring that fails to render fails the build). The home page is
# README.md, the changelog is CHANGELOG.md and the experiment-file reference is rendered from
# utpp.sim.config.json_schema, all while the site builds (tools/docs_hooks.py). The tutorials
# in docs/tutorials are jupytext percent-format notebooks, stored without outputs and executed
# by the build (mkdocs-jupyter, no cache: every build runs them).
site_name: utpp
site_description: "Unscented-transform pure pursuit: path tracking of autonomous vehicles under uncertainty"
docs_dir: docs
site_dir: site
strict: true
use_directory_urls: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight

markdown_extensions:
  - admonition
  - attr_list
  - md_in_html
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.inlinehilite

hooks:
  - tools/docs_hooks.py

validation:
  omitted_files: info
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

exclude_docs: |
  *.csv
  *.json
  *.toml

plugins:
  - search
  - mkdocs-jupyter:
      include: ["tutorials/*.py"]
      execute: true
      allow_errors: false
      include_source: true
      ignore_h1_titles: false
      kernel_name: python3
      cache: false
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: numpy
            show_root_heading: true
            show_root_full_path: false
            show_signature_annotations: true
            separate_signature: true
            signature_crossrefs: true
            merge_init_into_class: true
            members_order: source
            filters: ["!^_"]
            show_source: false
            heading_level: 2
            show_if_no_docstring: false

nav:
  - Home: index.md
  - Tutorials:
      - The paper in ten minutes: tutorials/paper_in_ten_minutes.py
      - Your own map: tutorials/your_own_map.py
      - Comparing controllers: tutorials/comparing_controllers.py
      - A real control loop: tutorials/real_control_loop.py
      - Learning a residual: tutorials/learning_a_residual.py
      - Your own controller: tutorials/your_own_controller.py
      - A dynamic vehicle: tutorials/a_dynamic_vehicle.py
  - Design:
      - Architecture: architecture.md
  - Guides:
      - Roads: roads.md
      - Maps and routes: maps.md
      - Trackers and your own controller: trackers.md
      - Reversing at cusps: reversing.md
      - Replaying a recorded drive: replay.md
      - Gymnasium environment: gym.md
      - Exact and osculating look-ahead: osculating_vs_exact.md
  - Results:
      - UTPP against PP: results.md
      - Baselines: baselines.md
      - Regimes: regimes.md
  - Reference:
      - API: api/index.md
      - Simulation: api/simulation.md
      - Roads and frames: api/roads.md
      - Controllers: api/controllers.md
      - Uncertainty: api/uncertainty.md
      - Vehicles: api/vehicles.md
      - Tracker: api/tracker.md
      - Studies and statistics: api/study.md
      - Gymnasium environment: api/envs.md
      - Errors: api/errors.md
      - Experiment files: reference/schema.md
  - Changelog: changelog.md
