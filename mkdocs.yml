# The documentation site: `make docs` builds it into site/ (mkdocs build --strict: any warning,
# a broken link or anchor, a missing snippet or a docstring griffe cannot read fails the build).
site_name: jaxpivot
site_description: Plan an arm's path, choose the pivoting action and time the motion so a grasped object swings to the wanted angle when the arm stops.
repo_name: jaxpivot
docs_dir: docs
site_dir: site
# page.html rather than page/: the built site opens from the file system, no server needed
use_directory_urls: false
strict: true
exclude_docs: |
  _hooks/

theme:
  name: material
  features:
    - navigation.sections
    - navigation.indexes
    - toc.follow
    - content.code.copy
  palette:
    scheme: default

extra_css:
  - stylesheets/extra.css

hooks:
  - docs/_hooks/jaxpivot_docs.py

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

markdown_extensions:
  - admonition
  - attr_list
  - def_list
  - footnotes
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.details
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true
  - pymdownx.highlight:
      anchor_linenums: false

plugins:
  - search
  - autorefs
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: ["."]
          options:
            docstring_style: google
            docstring_options:
              # the docstrings give units and shapes in words, the types are in the signatures
              warn_missing_types: false
              # "rtol, atol: ..." documents two parameters in one entry (shown as one row)
              warn_unknown_params: false
            extensions:
              - docs/_hooks/griffe_roles.py:SphinxRoles
            show_source: false
            show_root_heading: true
            show_root_full_path: false
            show_symbol_type_heading: true
            show_symbol_type_toc: true
            heading_level: 3
            members_order: source
            filters: ["!^_"]
            merge_init_into_class: true
            separate_signature: true
            show_signature_annotations: true
            signature_crossrefs: true
            docstring_section_style: table
            show_if_no_docstring: false

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Command line: cli.md
  - The method:
      - method/index.md
      - Pivot physics: method/physics.md
      - The pivoting action: method/action.md
      - The stop: method/stop.md
      - Timing law: method/timing.md
      - The integrated planner: method/planner.md
      - The three experiments: method/experiments.md
      - Robustness: method/robustness.md
  - User guide:
      - guide/index.md
      - Batched sweeps and studies: guide/sweeps.md
      - Friction fitting from logs: guide/fitting.md
      - Planning from a script: guide/scripting.md
      - Robot files: guide/robots.md
      - Scene files: guide/scenes.md
      - Output files: guide/outputs.md
      - Simulated execution: guide/simulation.md
      - ROS 2 bags: guide/ros.md
      - Replay in MuJoCo: guide/mujoco.md
      - The 3D replay page: guide/viewer.md
      - Compilation cache and cold start: guide/cache.md
  - Examples: examples.md
  - API reference:
      - api/index.md
      - jaxpivot: api/jaxpivot.md
      - jaxpivot.pivot: api/pivot.md
      - jaxpivot.sweeps: api/sweeps.md
      - jaxpivot.action: api/action.md
      - jaxpivot.fit: api/fit.md
      - jaxpivot.arm: api/arm.md
      - jaxpivot.path: api/path.md
      - jaxpivot.timing: api/timing.md
      - jaxpivot.task: api/task.md
      - jaxpivot.sim: api/sim.md
      - jaxpivot.viewer: api/viewer.md
      - jaxpivot.study: api/study.md
      - jaxpivot.kernels: api/kernels.md
      - jaxpivot.cache: api/cache.md
      - jaxpivot.errors: api/errors.md
  - Benchmarks:
      - benchmarks/index.md
      - Results: benchmarks/results.md
  - Design: design.md
