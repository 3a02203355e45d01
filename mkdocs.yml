# The docs site: `make docs` builds it with --strict into site/ (git-ignored).
# Pages under docs/ are written by hand; the reference, benchmarks and changelog pages are
# generated from the code at build time by docsgen/hooks.py (nothing of them is in docs/).
site_name: H∞ loop-shaping positioning suite
site_description: A ROS 2 node suite for precision positioning with H∞ loop shaping against friction
docs_dir: docs
site_dir: site
use_directory_urls: false
strict: true

theme:
  name: material
  # No web fonts: the site is read offline and from a clone; the system fonts serve.
  font: false
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight
  palette:
    - scheme: default
      primary: indigo
      toggle: {icon: material/brightness-7, name: Dark mode}
    - scheme: slate
      primary: indigo
      toggle: {icon: material/brightness-4, name: Light mode}

hooks:
  - docsgen/hooks.py

plugins:
  - search

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.details
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.inlinehilite

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - The hls command: cli.md
  - Tutorials:
      - What the model reproduces: reproduction.md
      - Precision when the friction changes: friction.md
      - Robustness sweeps: sweeps.md
      - Designs tuned for the worst case: tuning.md
      - Two-degree-of-freedom loop shaping: two-dof.md
      - The live view: live-view.md
      - ROS 2 Jazzy, real time and several axes: ros2.md
      - A CANopen drive: canopen.md
      - Commissioning a real axis: commissioning.md
      - Regression tests for your machine: regression.md
      - Goals from your own node (MoveTo): move_to.md
      - Safety of a running axis: safety.md
      - Reliability: reliability.md
  - Reference:
      - Nodes: reference/nodes.md
      - Messages: reference/messages.md
  - Architecture: architecture.md
  - Benchmarks: benchmarks.md
  - The paper: paper.md
  - Changelog: changelog.md
