"""The design layer of rftc: spec -> exact design -> render context -> artifacts.

Pure: no file writing, no CasADi, nothing from ``rftc.verification`` or the application
layer above it (import-linter enforces this; see pyproject.toml).
"""
