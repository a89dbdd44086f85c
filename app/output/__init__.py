"""Writing output: what -o may be, all-or-nothing file sets, streams, TOML, PNG figures, progress bars, the FMU's zip."""
