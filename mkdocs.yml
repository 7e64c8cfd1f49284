# The skytwin documentation site: `make docs` (or `python -m mkdocs build --strict`)
# builds it into site/; tests/test_docs.py builds it in strict mode in the suite.
# Offline on purpose: no web fonts (theme.font: false), no plugin that fetches anything
# (no social cards, no external inventories), search is bundled with the theme.
site_name: skytwin
site_description: Digital-twin-assisted UAV trajectory design (SA scheduling + TD3), documented
docs_dir: docs
site_dir: site
strict: true
exclude_docs: |
  /hooks.py
hooks:
  - docs/hooks.py

theme:
  name: material
  font: false
  features:
    - navigation.sections
    - content.code.copy

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            docstring_options:
              warn_unknown_params: false
              warn_missing_types: false
            show_source: false
            show_submodules: true
            members_order: source
            filters: ["!^_"]
            show_root_heading: true
            heading_level: 2

# Broken links, missing anchors and pages left out of the nav fail the strict build.
validation:
  nav:
    omitted_files: warn
    not_found: warn
    absolute_links: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Concepts: concepts.md
  - How-to:
      - Fly a mission: howto/mission.md
      - Train: howto/train.md
      - Evaluate: howto/evaluate.md
      - Reproduce the paper: howto/reproduce.md
      - Real cities and scenario files: howto/real-cities.md
      - Fleets: howto/fleets.md
      - Ray clusters: howto/ray.md
      - Hard cities (suites): howto/suites.md
      - Mission viewer: howto/viewer.md
  - Results:
      - Result tables: results.md
      - The report, by question (results/REPORT.md): repo/results/REPORT.md
      - "History: how the results came about": history.md
  - Design: design.md
  - API reference:
      - Overview: reference/index.md
      - Methods and policies: reference/methods.md
      - Config, seeds, paths: reference/config.md
      - World and radio: reference/world.md
      - Twin and shields: reference/twin.md
      - Scheduling: reference/scheduling.md
      - Planning: reference/planning.md
      - Env: reference/env.md
      - Agents: reference/agents.md
      - Learning: reference/learning.md
      - Flying and evaluation: reference/evaluation.md
      - Fleet: reference/fleet.md
      - Scenes and suites: reference/scenes.md
      - Command line and jobs: reference/jobs.md
      - Experiments and reports: reference/experiments.md
