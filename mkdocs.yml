# The documentation site. Build: pip install '.[docs]' && python -m mkdocs build --strict
# (executes the notebooks at small sizes; a broken link, an unresolved API reference or a failing
# notebook cell fails a strict build). Preview: python -m mkdocs serve.
site_name: ride_jax
site_description: Vehicle ride comfort in JAX, a 10-DOF full car with a seated driver
repo_name: ride_jax
docs_dir: docs
site_dir: site
strict: true
# Pages name the source files of the library, not paths inside docs/.
exclude_docs: |
  hooks.py
  griffe_roles.py
  __pycache__/

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - navigation.indexes
    - content.code.copy
    - search.highlight
  palette:
    - scheme: default
      primary: indigo
      toggle:
        icon: material/brightness-7
        name: Dark mode
    - scheme: slate
      primary: indigo
      toggle:
        icon: material/brightness-4
        name: Light mode

extra_css:
  - stylesheets/extra.css

# docs/hooks.py: the command-line reference from the argparse parser, the notebooks from
# notebooks/ at the repository root (executed at small sizes), BENCHMARKS.md in the site.
hooks:
  - docs/hooks.py

plugins:
  - search
  - mkdocs-jupyter:
      include: ["notebooks/*.ipynb"]
      # RIDE_JAX_DOCS_EXECUTE=false renders the notebooks without running them (a quick preview).
      execute: !ENV [RIDE_JAX_DOCS_EXECUTE, true]
      allow_errors: false  # a failing cell fails the build
      cache: false         # the cache is keyed on the notebook only, not on the library
      include_source: true
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            docstring_options:
              # The docstrings group arguments ("road, speed, duration: ...") and state units,
              # not types, in prose; the signature carries the annotations.
              warn_unknown_params: false
              warn_missing_types: false
            extensions:
              - docs/griffe_roles.py
            show_root_heading: true
            show_root_full_path: true
            show_root_toc_entry: true
            show_source: false
            show_bases: false
            show_signature_annotations: true
            separate_signature: true
            line_length: 90
            signature_crossrefs: true
            members_order: source
            merge_init_into_class: true
            filters: ["!^_"]
            heading_level: 2
            show_if_no_docstring: false  # dataclass fields are listed, with units, in the class docstring
            inherited_members: false

markdown_extensions:
  - admonition
  - attr_list
  - md_in_html
  - tables
  - toc:
      permalink: true
  - pymdownx.details
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.inlinehilite
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - The model: model.md
  - Architecture: architecture.md
  - Validation: validation.md
  - How-to guides:
      - Roads: guides/roads.md
      - Responses in time and frequency: guides/responses.md
      - Comfort: guides/comfort.md
      - Whole-body vibration and exposure: guides/whole-body.md
      - Tuning: guides/tuning.md
      - Nonlinear and semi-active: guides/nonlinear.md
      - Sweeps at scale: guides/sweeps.md
      - Measured data: guides/measured.md
      - Command-line errors: guides/cli.md
  - Notebooks:
      - Paper reproduction: notebooks/01_paper_reproduction.ipynb
      - Exploring the design: notebooks/02_explore.ipynb
      - Tuning: notebooks/03_tuning.ipynb
      - Nonlinear and semi-active: notebooks/04_nonlinear.ipynb
      - Roads (OpenCRG, measured profiles): notebooks/05_roads.ipynb
      - From a test drive: notebooks/06_test_drive.ipynb
  - Reference:
      - Command line: reference/cli.md
      - API:
          - reference/api/index.md
          - Vehicle and model: reference/api/vehicle.md
          - Modes: reference/api/modes.md
          - Roads: reference/api/roads.md
          - Time domain: reference/api/simulate.md
          - Frequency domain: reference/api/frequency.md
          - Comfort and weighting: reference/api/comfort.md
          - Seat and lift-off: reference/api/seat.md
          - Whole-body comfort: reference/api/whole-body.md
          - Exposure: reference/api/exposure.md
          - Nonlinear: reference/api/nonlinear.md
          - Design, problems and tuning: reference/api/design.md
          - Batch evaluation: reference/api/batch.md
          - Plots: reference/api/plots.md
          - Paper and cross-checks: reference/api/paper.md
          - Runtime: reference/api/runtime.md
  - Gallery: gallery.md
  - Benchmarks: benchmarks.md
