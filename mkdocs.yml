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
      # - Limits: limits.md                    (issue 27, added when merged)
  - The controller:
      - The generated C: c-api.md
      - Targets: targets.md
      # - Cortex-M targets: targets-cortex-m.md  (issue 26, added when merged)
      # - Python API: python-api.md              (issue 25, added when merged)
  - Checking it:
      - Verification: verification.md
      - The report and the experiments: report.md
      - Multi-joint designs: multi-joint.md
  - Real sensors:
      - Sensors, sweeps and tuning: sweeps.md
      # - Tuning: tuning.md                      (issue 24, added when merged)
  - Numbers:
      - Benchmarks: benchmarks.md
      - Measurements: measurements.md
  - Development: development.md
