"""Strict parsing of the numbers a spec may hold, into exact ``Fraction``s.

Accepted: TOML integers; TOML floats (read by their shortest decimal repr, which is the
decimal the user typed); strings holding a decimal (``"4.15e-6"``) or a fraction of two
decimals (``"7/10"``, ``"1/4.15e-6"``). Complex poles are strings such as ``"-3+4j"``.
Nothing is ever evaluated: the grammar is a regular expression.
"""

from __future__ import annotations

import math
import re
from fractions import Fraction

from rftc.designer.errors import SpecError

# ASCII digits only ([0-9], not \d, which also takes "١٢" and full-width "１２")
_UNSIGNED = r"(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?"
#: the blanks a number may carry around it (and around a complex pole's sign): ASCII space
#: and tab; another blank (U+00A0, U+3000, ...) is refused rather than silently dropped
_BLANKS = " \t"
_DECIMAL = re.compile(rf"[+-]?{_UNSIGNED}")
_RATIO = re.compile(rf"(?P<num>[+-]?{_UNSIGNED})/(?P<den>[+-]?{_UNSIGNED})")
_COMPLEX = re.compile(rf"(?P<re>[+-]?{_UNSIGNED})?(?P<im>[+-](?:{_UNSIGNED})?|{_UNSIGNED})[jJ]")
_MAX_EXPONENT = 400  # keeps "1e999999999" from building a huge integer
#: digits of a typed mantissa: a double carries 17, an exact decimal rarely more than 20
MAX_TYPED_DIGITS = 100
#: digits of the numerator or denominator of any exact number rftc derives and prints;
#: below Python's 4300-digit limit on int <-> str conversion, the real ceiling
MAX_EXACT_DIGITS = 4000
_LARGEST, _SMALLEST = Fraction(10) ** 300, Fraction(10) ** -300  # well inside a double's range
_EXACT_LIMIT = 10**MAX_EXACT_DIGITS


def _decimal(text: str, field: str) -> Fraction:
    mantissa, _, exponent = text.lower().partition("e")
    if sum(ch in "0123456789" for ch in mantissa) > MAX_TYPED_DIGITS:
        raise SpecError(field, f"must have at most {MAX_TYPED_DIGITS} digits before the exponent", text)
    if exponent and (len(exponent.lstrip("+-").lstrip("0")) > 3 or abs(int(exponent)) > _MAX_EXPONENT):
        raise SpecError(field, f"exponent must be within ±{_MAX_EXPONENT}", text)
    return Fraction(text)


def _in_range(number: Fraction, field: str, value: object) -> Fraction:
    if not in_double_range(number):
        raise SpecError(field, "must be 0 or of magnitude within [1e-300, 1e300]", value)
    return number


def in_double_range(value: Fraction) -> bool:
    """True when ``value`` is 0 or of a magnitude :func:`parse_number` accepts, [1e-300, 1e300]."""
    return value == 0 or _SMALLEST <= abs(value) <= _LARGEST


def printable(value: Fraction) -> bool:
    """True when numerator and denominator have at most MAX_EXACT_DIGITS digits each."""
    return bool(abs(value.numerator) < _EXACT_LIMIT and value.denominator < _EXACT_LIMIT)


def decimal_exponent(value: Fraction) -> int:
    """About log10|value| (within 1), from bit lengths: safe for numbers too long to print."""
    if value == 0:
        return 0
    bits = abs(value.numerator).bit_length() - value.denominator.bit_length()
    return math.floor(bits * math.log10(2))


def parse_number(value: object, field: str) -> Fraction:
    """Return ``value`` as an exact Fraction or raise SpecError naming ``field``.

    Every number ends up in double arithmetic (the reference, the C), so magnitudes must
    lie in [1e-300, 1e300] (or be 0).
    """
    return _in_range(_parse(value, field), field, value)


def _parse(value: object, field: str) -> Fraction:
    if isinstance(value, bool):
        raise SpecError(field, "must be a number, not a boolean", value)
    if isinstance(value, int):
        return Fraction(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise SpecError(field, "must be a finite number", value)
        return Fraction(repr(value))
    if not isinstance(value, str):
        raise SpecError(field, 'must be a number or a string such as "7/10"', value)
    text = value.strip(_BLANKS)
    if _DECIMAL.fullmatch(text):
        return _decimal(text, field)
    ratio = _RATIO.fullmatch(text)
    if ratio:
        den = _decimal(ratio["den"], field)
        if den == 0:
            raise SpecError(field, "denominator must not be zero", value)
        return _decimal(ratio["num"], field) / den
    raise SpecError(field, 'must be a decimal or a fraction p/q such as "7/10"', value)


def parse_pole(value: object, field: str) -> tuple[Fraction, Fraction]:
    """Return a pole as (real part, imaginary part), both exact and each within the range
    of :func:`parse_number`."""
    if isinstance(value, str) and value.strip(_BLANKS).lower().endswith("j"):
        text = re.sub(r"([^eE \t])[ \t]*([+-])[ \t]*", r"\1\2", value.strip(_BLANKS))  # "-1.5 - 2j": blanks only around a sign
        match = _COMPLEX.fullmatch(text)
        if not match:
            raise SpecError(field, 'must be a real number or a complex string such as "-3+4j"', value)
        re_part = _decimal(match["re"], field) if match["re"] else Fraction(0)
        im_text = match["im"]
        im_part = Fraction(f"{im_text}1") if im_text in "+-" else _decimal(im_text, field)
        return _in_range(re_part, field, value), _in_range(im_part, field, value)
    return parse_number(value, field), Fraction(0)


def format_fraction(value: Fraction) -> str:
    """Exact text of a Fraction: ``"7/13"``, ``"600"``."""
    return str(value.numerator) if value.denominator == 1 else f"{value.numerator}/{value.denominator}"


def format_pole(pole: tuple[Fraction, Fraction]) -> str:
    re_part, im_part = pole
    if im_part == 0:
        return format_fraction(re_part)
    sign = "+" if im_part > 0 else "-"
    return f"{format_fraction(re_part)}{sign}{format_fraction(abs(im_part))}j"
