site_name: countgrid
site_description: Pecyna & Cangelosi's neuro-robotics model of learning to count with pointing, as declarative experiment grids
repo_name: countgrid
docs_dir: docs
strict: true
theme:
  name: material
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
  - pymdownx.arithmatex:
      generic: true
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            show_source: false
            docstring_style: google
            show_root_heading: true
            heading_level: 2
validation:
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - The model: model.md
  - The robot: robot.md
  - Reproducing the paper: reproducing.md
  - Agreement with the paper: agreement.md
  - An example report: report-example.md
  - Which reading explains the paper: fit.md
  - The fit's results: fit-results.md
  - Adding a condition and a study: conditions.md
  - Readings and sensitivity: readings.md
  - The search (Optuna): search.md
  - Multiruns and clusters: clusters.md
  - The results store: store.md
  - Future work:
      - Continuous time: future/continuous.md
      - Phonetic number words: future/phonetic.md
      - The robot sees (camera): future/camera.md
      - A look inside the networks: future/inspect.md
  - What a run leaves: outputs.md
  - When something goes wrong: troubleshooting.md
  - Speed: speed.md
  - Start-up: startup.md
  - For contributors: contributing.md
  - Reference:
      - Configuration: reference/config.md
      - Python API: reference/api.md
  - Citing: citing.md
