# The documentation site: `scripts/docs.sh` builds it into site/ (`--serve` to preview).
# strict: every warning (a broken link, a missing page or reference) fails the build.
site_name: drone_energy
site_description: Onboard energy management for drone swarms on ROS 2 Jazzy
repo_name: drone_energy
docs_dir: docs
site_dir: site
strict: true
exclude_docs: |
  _hooks/
validation:
  nav:
    omitted_files: info
    not_found: warn
    absolute_links: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn
hooks:
  - docs/_hooks/hooks.py
theme:
  name: material
  features:
    - navigation.sections
    - navigation.indexes
    - content.code.copy
    - search.highlight
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            show_source: false
            show_root_heading: true
            heading_level: 2
            members_order: source
            docstring_style: google
            show_if_no_docstring: false
            filters: ["!^_"]
markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.details
  - pymdownx.highlight
  - pymdownx.inlinehilite
nav:
  - Home: index.md
  - Concepts:
      - concepts/index.md
      - The model: concepts/model.md
      - The belief: concepts/belief.md
      - The (s, S) policy: concepts/policy.md
      - Risk: concepts/risk.md
      - The way home: concepts/way_home.md
  - Tutorials:
      - tutorials/index.md
      - Simulate a swarm: tutorials/simulate-swarm.md
      - Next to an autopilot: tutorials/autopilot.md
      - Calibrate from a log: tutorials/calibrate.md
  - User guide:
      - guide/index.md
      - The core: guide/core.md
      - Safety: guide/safety.md
      - Shared charging pads: guide/pads.md
      - Swarm missions: guide/swarm.md
      - Several hosts, radio faults: guide/multihost.md
      - Recording and replay: guide/recording.md
      - ROS 2 runtime: guide/runtime.md
      - MAVLink bridge: guide/mavlink.md
      - Learning: guide/learning.md
  - Reference:
      - reference/index.md
      - Command line: reference/cli.md
      - Nodes: reference/nodes.md
      - Python API:
          - reference/api/index.md
          - reference/api/core.md
          - reference/api/pads.md
          - reference/api/swarm.md
          - reference/api/autopilot.md
          - reference/api/learn.md
          - reference/api/logs.md
          - reference/api/experiments.md
          - reference/api/msg_adapters.md
      - File formats: reference/file-formats.md
  - Results:
      - results/index.md
      - Paper comparison: results/paper_comparison.md
      - Table 2: results/table2.md
      - Safety frontier: results/safety_frontier.md
      - The way home: results/way_home.md
      - Shared charging pads: results/pads.md
      - Scaling: results/scaling.md
      - DDPG benchmarks: results/ddpg_benchmarks.md
  - Design notes: design.md
