"""The commands: what each ``rftc`` subcommand does once the CLI has parsed it."""
