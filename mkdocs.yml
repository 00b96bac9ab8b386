site_name: arcnav
site_description: Path planning and navigation for elongate multi-legged robots that steer with their body wave
docs_dir: docs
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight
hooks:
  - docs/hooks/cli_help.py
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_signature_annotations: true
            separate_signature: true
            merge_init_into_class: true
            heading_level: 3
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
exclude_docs: |
  hooks/
not_in_nav: |
  figures/
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Concepts:
      - The gait and the primitive library: gait-and-library.md
      - Maps and collision: maps-and-collision.md
      - The planner: planner.md
      - The closed loop: closed-loop.md
  - Guides:
      - Calibration: calibration.md
      - The robot and its servos: robot.md
      - The physics plant: physics-plant.md
      - ROS 2: ros2.md
      - Sweeps on a cluster: sweeps.md
      - Plans and runs in Rerun: rerun.md
  - Reference:
      - Command line: cli.md
      - Map files: map-format.md
      - The run log: run-format.md
      - Python API: api.md
      - Package layout: layout.md
      - GM analysis: gm-analysis.md
  - Results:
      - Tests and status: status.md
