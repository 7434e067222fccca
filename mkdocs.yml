site_name: pm_pin
site_description: Closed-chain mechanisms on Pinocchio, and the 3-PSU/S rotational parallel mechanism
docs_dir: docs
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
nav:
  - Home: index.md
  - How we read the paper: paper.md
  - Kinematics and assembly modes: kinematics.md
  - Any closed chain (example robots): robots.md
  - Machines (any chain, end to end): machines.md
  - The compiled core: core.md
  - Workspace: workspace.md
  - Dynamics and the drive: dynamics.md
  - LinuxCNC: linuxcnc.md
  - Calibration: calibration.md
  - API reference: api.md
exclude_docs: |
  _hooks.py
hooks:
  - docs/_hooks.py
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            members_order: source
            show_if_no_docstring: false
            filters: ["!^_"]
