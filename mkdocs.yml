# The documentation site: `mkdocs build --strict` (tests/test_docs.py builds it), `mkdocs serve` to read it.
# Pages are plain Markdown in docs/ that also read on GitHub; the committed boards (leaderboard/), the
# baseline configs (baselines/*.toml) and the task specs (tasks/) are added to the site by
# scripts/mkdocs_hooks.py, so a page's link to ../leaderboard/v2/README.md works in both places.
site_name: sgbench
site_description: A benchmark suite for scene-graph-based robot navigation on SAPIEN / ManiSkill3
docs_dir: docs
site_dir: site
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
  palette:
    primary: blue grey
hooks:
  - scripts/mkdocs_hooks.py
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: sphinx
            show_source: false
            show_root_heading: true
            show_if_no_docstring: false
            members_order: source
            heading_level: 3
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Tasks and the episode: tasks.md
  - Protocols v1 and v2: protocols.md
  - Scene graphs and builders: scene-graphs.md
  - Encoders: encoders.md
  - Agents: agents.md
  - Plugins: plugins.md
  - RL tooling: rl-tooling.md
  - Baselines: baselines.md
  - Robustness: robustness.md
  - Speed: speed.md
  - Python API: api.md
  - Command line: cli.md
  - Leaderboards: leaderboards.md
