site_name: piezotrack
site_description: Learned trajectory tracking control (Closed-LSTM) for closed-loop piezoelectric actuators, with a digital twin
docs_dir: docs
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.suggest

validation:
  # the benchmark records' pages (docs/results/, generated) are reached from their list, not the nav
  omitted_files: info
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.details
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true

# the math (pymdownx.arithmatex) becomes MathML when the site is built: no script, no CDN
hooks:
  - docs_hooks/mathml.py

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: numpy
            show_submodules: true
            show_source: false
            members_order: source
            heading_level: 2
            show_root_heading: false
            show_if_no_docstring: false
            filters: ["!^_"]

nav:
  - Home: index.md
  - Tutorials:
      - The twin: tutorials/twin.md
      - A closed-loop rig: tutorials/closed_loop_rig.md
      - An open-loop actuator: tutorials/open_loop.md
      - Real-time deployment: deployment.md
      - Presets: tutorials/presets.md
      - Sweeps and tuning on Ray: tutorials/sweeps.md
      - Reproducing the paper: tutorials/paper.md
  - How-to guides:
      - File formats: file_formats.md
      - Units: howto/units.md
      - Other loop rates: howto/loop_rates.md
      - Fast tracking: howto/fast_tracking.md
      - Adding a method: howto/adding_a_method.md
      - Adding a plant: howto/adding_a_plant.md
  - The method: method.md
  - API reference:
      - piezotrack.trajectory: reference/trajectory.md
      - piezotrack.plant: reference/plant.md
      - piezotrack.motion: reference/motion.md
      - piezotrack.analysis.metrics: reference/metrics.md
      - piezotrack.characterize: reference/characterize.md
      - piezotrack.trajectories.excitation: reference/excitation.md
      - piezotrack.trajectories: reference/trajectories.md
      - piezotrack.twin: reference/twin.md
      - piezotrack.learn: reference/learn.md
      - piezotrack.baselines: reference/baselines.md
      - piezotrack.methods: reference/methods.md
      - piezotrack.deploy: reference/deploy.md
      - piezotrack.io: reference/io.md
      - piezotrack.experiments: reference/experiments.md
      - piezotrack.sweep: reference/sweep.md
      - piezotrack.errors: reference/errors.md
      - Other modules: reference/other.md
  - Results:
      - Summary: results.md
      - Benchmark records: results/benchmarks.md
      - Notes:
          - notes/index.md
          - The demo: notes/demo.md
          - The twin's checks: notes/twin_checks.md
          - Over seeds: notes/seed_spread.md
          - Ablations: notes/ablations.md
          - The accuracy frontier: notes/accuracy_frontier.md
          - Section 4 on the twin: notes/reproduction.md
          - The paper preset: notes/paper_preset.md
          - The presets sweep: notes/presets_sweep.md
          - Tuning on a preset: notes/tuning.md
          - Other loop rates: notes/loop_rates.md
          - Fast tracking: notes/fast_tracking.md
          - Real time: notes/real_time.md
          - Bad input: notes/bad_input.md
          - CI and start-up: notes/ci_and_startup.md
  - Development: development.md
