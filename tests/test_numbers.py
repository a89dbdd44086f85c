from __future__ import annotations

from fractions import Fraction as F

import pytest

from rftc.designer.errors import SpecError
from rftc.designer.numbers import format_fraction, format_pole, parse_number, parse_pole


@pytest.mark.parametrize(
    ("text", "value"),
    [
        (120, F(120)),
        ("7/10", F(7, 10)),
        ("-2/15", F(-2, 15)),
        ("4.15e-6", F(415, 10**8)),
        (4.15e-6, F(415, 10**8)),
        ("1/4.15e-6", F(10**8, 415)),
        (" 0.5 ", F(1, 2)),
        (".25", F(1, 4)),
        ("1e3", F(1000)),
    ],
)
def test_accepts_exact_numbers(text, value):
    assert parse_number(text, "f") == value


@pytest.mark.parametrize(
    "text",
    ["", "abc", "1/0", "__import__('os')", "1+1", "1//2", "0x10", "nan", "inf", "1e", "--1", True, None, [1], {}, float("nan"), "1e99999"],
)
def test_rejects_everything_else(text):
    with pytest.raises(SpecError) as err:
        parse_number(text, "observer.iota")
    assert str(err.value).startswith("observer.iota: ")


@pytest.mark.parametrize(
    ("text", "pole"),
    [
        ("-3+4j", (F(-3), F(4))),
        ("-3-4j", (F(-3), F(-4))),
        ("-1.5 - 2j", (F(-3, 2), F(-2))),
        ("-2j", (F(0), F(-2))),
        ("-1+j", (F(-1), F(1))),
        (-7, (F(-7), F(0))),
        ("-7/2", (F(-7, 2), F(0))),
    ],
)
def test_poles(text, pole):
    assert parse_pole(text, "p") == pole


@pytest.mark.parametrize("text", ["-3+4i", "j", "-3+4jj", "3+-4j", "(1+2j)"])
def test_bad_poles(text):
    with pytest.raises(SpecError):
        parse_pole(text, "p")


def test_formatting_round_trips():
    for value in (F(7, 13), F(-600), F(0)):
        assert parse_number(format_fraction(value), "f") == value
    assert parse_pole(format_pole((F(-3), F(-4))), "p") == (F(-3), F(-4))


# issue 27: digits other than ASCII 0-9 and blanks other than space and tab are refused,
# not read as the number they look like (Python's \d and int() take every Unicode digit).
@pytest.mark.parametrize("text", ["١٢", "１２", "1２", "\u00a012", "12\u3000", "1\u20092", "1 2", "7 /10", "٧/١٠", "1e٣"])
def test_rejects_unicode_digits_and_other_blanks(text):
    with pytest.raises(SpecError, match=r"^f: "):
        parse_number(text, "f")


@pytest.mark.parametrize("text", ["-３+4j", "-3+4\u00a0j", "-1 .5-2j", "1 2j", "1e -3j"])
def test_rejects_unicode_digits_and_blanks_inside_poles(text):
    with pytest.raises(SpecError, match=r"^p: "):
        parse_pole(text, "p")
