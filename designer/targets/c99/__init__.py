"""The C99 target: render context, printer, tunable gains and multi-joint C."""
