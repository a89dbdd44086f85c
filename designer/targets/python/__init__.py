"""The Python target: the C99 controller behind a ctypes module."""
