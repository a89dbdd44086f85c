"""The checks of rftc verify: the generated C against the reference, within round-off, on the host and on the board."""
