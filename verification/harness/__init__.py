"""The C harness: compile, load, drive, replay and close the loop on the generated C."""
