"""The Cortex-M targets: the C99 controller with a board's startup, linker script and main."""
