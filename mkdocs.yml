# The documentation site: `make docs` builds it into site/ (mkdocs build --strict).
# Everything it needs comes from the `docs` extra (pyproject.toml); nothing is loaded
# from the web at build or view time: no web fonts, math is rendered to MathML at build
# time (l2m4m, latex2mathml) and shown by the browser itself.
site_name: sapsom_rs
site_description: >-
  State-action-prediction self-organizing maps (Stetter & Lang): a Rust core, a Python
  front, a no_std inference crate and a C ABI.
docs_dir: docs
site_dir: site
use_directory_urls: false

# Dead links and anchors fail the strict build too.
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

extra:
  generator: false

extra_css:
  - stylesheets/extra.css

theme:
  name: material
  font: false # system fonts: the site loads nothing from a font service
  features:
    - navigation.sections
    - navigation.top
    - navigation.footer
    - content.code.copy
    - toc.follow
  palette:
    - scheme: default
      primary: indigo
      accent: indigo

nav:
  - Home: index.md
  - Gallery: gallery.md
  - Getting started: getting-started.md
  - The method: method.md
  - Tutorials:
      - Reproduce the paper: tutorials/reproduce.md
      - Solve a task: tutorials/solve.md
      - A study over seeds, local or on Dask: tutorials/study.md
      - The Python API: tutorials/python-api.md
      - "Embedded inference: Rust, no_std and C": tutorials/embedded.md
      - One-shot imitation: tutorials/imitate.md
  - Results:
      - The paper's experiments: results/paper.md
      - The improved agent: results/beyond.md
      - Predictions within a unit: results/readouts.md
      - Other environments: results/tasks.md
      - One-shot imitation: results/imitation.md
      - Figures: figures.md
  - Guarantees and departures: guarantees.md
  - Benchmarks: benchmarks.md
  - Tuning history: tuning.md
  - API reference:
      - reference/index.md
      - sapsom_rs: reference/sapsom_rs.md
      - sapsom_rs._core: reference/core.md
      - sapsom_rs.agent: reference/agent.md
      - sapsom_rs.env: reference/env.md
      - sapsom_rs.recipes: reference/recipes.md
      - sapsom_rs.baselines: reference/baselines.md
      - sapsom_rs.studies: reference/studies.md
      - Paper reproduction: reference/paper.md
      - Tasks: reference/tasks.md
      - Imitation: reference/imitation.md

markdown_extensions:
  - abbr
  - admonition
  - attr_list
  - md_in_html
  - def_list
  - footnotes
  - tables
  - toc:
      permalink: true
  - pymdownx.details
  - pymdownx.highlight:
      anchor_linenums: false
  - pymdownx.inlinehilite
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true
  # $...$ and $$...$$ become MathML when the site is built (no script, no CDN).
  - l2m4m:LaTeX2MathMLExtension

exclude_docs: |
  hooks.py
  griffe_doctest.py
  figures/build.py

hooks:
  - docs/hooks.py

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          # Read statically from the source tree: the Rust extension's API is its stub,
          # python/sapsom_rs/_core.pyi, so nothing has to be built first.
          paths: [python]
          options:
            # Doctest examples in docstrings as code blocks (docs/griffe_doctest.py).
            extensions:
              - docs/griffe_doctest.py:DoctestFences
            docstring_style: google
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_symbol_type_heading: true
            show_symbol_type_toc: true
            show_signature_annotations: true
            separate_signature: true
            signature_crossrefs: true
            members_order: source
            filters: ["!^_[^_]", "!^__"]
            merge_init_into_class: true
            show_if_no_docstring: true
            heading_level: 2
