# The documentation site. Build: .venv/bin/mkdocs build --strict (part of `make test`);
# preview: .venv/bin/mkdocs serve, or open site/index.html from disk (the built site
# needs no network: equations are MathML rendered at build time by docs/hooks/math.py,
# fonts are the system's, and links point to .html files). The configuration and CLI
# references are generated from the code at build time by docs/hooks/gen_reference.py.
site_name: dynrl
site_description: Reinforcement learning in environments that change while the agent learns.
docs_dir: docs
site_dir: site
use_directory_urls: false  # page links end in .html: the site works from file://

theme:
  name: material
  font: false  # system fonts: nothing loaded from Google Fonts
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight
  palette:
    - scheme: default
      toggle: {icon: material/brightness-7, name: Dark mode}
    - scheme: slate
      toggle: {icon: material/brightness-4, name: Light mode}

hooks:
  - docs/hooks/gen_reference.py
  - docs/hooks/math.py

# docs/hooks/ holds Python, not pages
exclude_docs: |
  hooks/

# MkDocs' defaults, plus: a link to a missing #anchor is an error too
validation:
  anchors: warn

plugins:
  - search
  # search from file:// too: the index is written as a script (search/search_index.js),
  # which a page loads without a server
  - offline
  - autorefs
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          options:
            extensions:
              - docs/hooks/griffe_roles.py:RolesToAutorefs
            docstring_style: google
            docstring_options:
              # macd_update documents two arguments on one line ("k_short, k_long: ...");
              # every signature is annotated (mypy checks it), so nothing is lost
              warn_unknown_params: false
              warn_missing_types: false
            show_if_no_docstring: true
            show_source: true
            show_root_heading: true
            show_root_full_path: true
            show_signature_annotations: true
            separate_signature: true
            members_order: source
            filters: ["!^_"]
            heading_level: 2

markdown_extensions:
  - admonition
  - attr_list
  - md_in_html
  - tables
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.details
  - pymdownx.highlight
  - pymdownx.inlinehilite
  - pymdownx.superfences
  - pymdownx.snippets:
      check_paths: true

extra_css:
  - stylesheets/extra.css

# the offline plugin's web-worker shim, served with the site rather than from a CDN (a
# polyfill whose name says iframe-worker stops the plugin from adding the CDN's)
extra:
  polyfills:
    - javascripts/iframe-worker-shim.js


nav:
  - Home: index.md
  - Quickstart: quickstart.md
  - Concepts: concepts.md
  - Assumptions: assumptions.md
  - Reference:
      - Configuration: reference/config.md
      - Command line: reference/cli.md
  - How-to:
      - Draw your own room: howto/own-room.md
      - Add a detector: howto/add-detector.md
      - Sweeps on Dask and Slurm: howto/dask.md
      - Use the Gymnasium env: howto/gymnasium.md
      - "Deep RL: recipes and the detector": howto/deep-rl.md
      - Analyse results in Python: howto/analyse-python.md
  - Architecture: architecture.md
  - Sweeps: sweep.md
  - Metrics: metrics.md
  - Performance: performance.md
  - Results: results.md
  - Fidelity study: fidelity.md
  - Beyond the paper: beyond.md
  - The detector on a deep agent: sb3-detection.md
  - Errors: errors.md
  - API reference:
      - dynrl_cli.config: api/config.md
      - dynrl_cli.world.layout: api/layout.md
      - dynrl_cli.world.validate: api/validate.md
      - dynrl_cli.world.motion: api/motion.md
      - dynrl_cli.world.render: api/render.md
      - dynrl_cli.world.schedule: api/schedule.md
      - dynrl_cli.world.physics: api/physics.md
      - dynrl_cli (Python API): api/api.md
      - dynrl_cli.env: api/env.md
      - dynrl_cli.vector_env: api/vector_env.md
      - dynrl_cli.agents.qlearning: api/qlearning.md
      - dynrl_cli.agents.detector: api/detector.md
      - dynrl_cli.agents.streaming: api/streaming.md
      - dynrl_cli.agents.registry: api/registry.md
      - dynrl_cli.sb3: api/sb3.md
      - dynrl_cli.wrappers: api/wrappers.md
      - dynrl_cli.experiment.spec: api/spec.md
      - dynrl_cli.experiment.engine: api/engine.md
      - dynrl_cli.experiment.runner: api/runner.md
      - dynrl_cli.experiment.store: api/store.md
