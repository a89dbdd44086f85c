"""Processor in the loop: the controller on an emulated Cortex-M board, the plant on the host; its bound and the sign-off facts."""
