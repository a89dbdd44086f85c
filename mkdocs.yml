# The user documentation, built by .ci/run with `mkdocs build --strict` (a broken link or
# anchor fails CI). Locally: .venv/bin/mkdocs serve, or mkdocs build --strict -d /tmp/site.
site_name: rftc
site_description: Exact design, C code generation and verification of robust finite-time output feedback
docs_dir: docs
site_dir: site
strict: true
theme:
  name: mkdocs
validation:
  omitted_files: info      # a page not (yet) in the nav below is reported, not an error
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
markdown_extensions:
  - toc:
      permalink: true
  - tables
  - fenced_code
nav:
  - Home: index.md
  - Using rftc:
      - Command line: cli.md
      - Output and exit codes: output.md
      - The spec: spec.md
      - Limits: limits.md
  - The controller:
      - The generated C: c-api.md
      - Targets: targets.md
      - Cortex-M targets and PIL: targets-cortex-m.md
      - Python API: python-api.md
  - Checking it:
      - Verification: verification.md
      - The report and the experiments: report.md
      - Multi-joint designs: multi-joint.md
      - Multi-joint verify: multi-joint-verify.md
      - The time limit of rftc verify: verify-time-limit.md
  - Real sensors:
      - Sensors, sweeps and tuning: sweeps.md
      - Tuning for a sensor: tuning.md
  - Numbers:
      - Benchmarks: benchmarks.md
      - Measurements: measurements.md
  - Development: development.md
