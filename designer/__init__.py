"""rftc: exact design, C generation and verification of robust finite-time output feedback."""

from designer.design import Design, derive
from designer.errors import CheckFailed, RftcError, SpecError
from designer.spec import Spec, load_spec, parse_spec

__all__ = [
    "CheckFailed",
    "Design",
    "RftcError",
    "Spec",
    "SpecError",
    "derive",
    "load_spec",
    "parse_spec",
]
