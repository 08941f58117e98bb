# The docs site: `pip install -e '.[docs]'`, then `mkdocs serve` (or `mkdocs build --strict`,
# which the suite runs: tests/test_docs.py). The protocol pages include protocol/*.md.
site_name: commserver
site_description: A standalone network service that emulates the radio between simulated robots.
docs_dir: docs
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.suggest
  palette:
    scheme: default
    primary: indigo
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Concepts: concepts.md
  - Radio:
      - Channel models: radio.md
      - The shared medium: medium.md
      - How realistic is it?: realism.md
  - Experiments: experiments.md
  - Tracing: tracing.md
  - Panel and HTTP API: panel.md
  - Recipes:
      - recipes/index.md
      - Watch a live swarm: recipes/live-swarm.md
      - A SubT-like radio: recipes/subt-radio.md
      - A netem-like radio: recipes/netem-radio.md
      - A Wi-Fi-like radio: recipes/wifi-radio.md
      - Connect IR-SIM: recipes/irsim.md
      - Run a sweep: recipes/sweep.md
      - Replay and ask what if: recipes/what-if.md
  - Deployment:
      - deployment.md
      - Configuration: configuration.md
  - Performance:
      - performance.md
      - Swarm scale and the C relay: swarm.md
      - Scaling: scaling.md
  - Reliability: reliability.md
  - Security: security.md
  - Reproducibility: reproducibility.md
  - Unmodified stacks (IP mode, UDP bridge): ip-mode.md
  - Clients:
      - Client errors and settings: clients.md
      - C++ client: cpp.md
      - PettingZoo adapter: pettingzoo.md
      - VMAS: vmas.md
  - Protocol:
      - protocol/README.md
      - Robot endpoint: protocol/robot.md
      - Environment endpoint: protocol/environment.md
      - Control endpoint: protocol/control.md
      - HTTP: protocol/http.md
      - Decision trace: protocol/trace.md
  - API reference: reference.md
  - Architecture (contributors): architecture.md
markdown_extensions:
  - admonition
  - attr_list
  - md_in_html
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
plugins:
  - search
  - include-markdown
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            show_source: false
            show_root_heading: false
            show_root_toc_entry: false
            members_order: source
            docstring_style: google
            filters: ["!^_"]
            show_signature_annotations: true
            separate_signature: true
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
