"""The spec: the strict TOML parse, its text bounds, the design name's rules, the spec at run-time settings."""
