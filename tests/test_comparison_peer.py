"""The spec's [comparison] (the linear design rftc tune tuned for the sensor): parsed strictly,
the peer every comparison of the build report uses, and the words that say which peer it is."""

from __future__ import annotations

import tomllib
from fractions import Fraction
from pathlib import Path

import pytest

from rftc.commands.build import comparison_intro
from rftc.designer.design import derive
from rftc.designer.errors import SpecError
from rftc.designer.polynomials import coefficients
from rftc.designer.spec.model import parse_spec
from rftc.output.toml_out import dumps
from rftc.reporting.robustness import peer_words, plan

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "paper-manipulator.toml"
PEER = {
    "kind": "tuned-linear",
    "disturbance_order": 2,
    "controller": {"poles": {"bandwidth": "150", "damping": "0.9"}},
    "observer": {"poles": {"bandwidth": "450", "damping": "0.8"}},
}


def _doc(comparison=None):
    doc = tomllib.loads(EXAMPLE.read_text())
    if comparison is not None:
        doc["comparison"] = comparison
    return doc


def test_the_peer_is_the_stated_linear_design_and_without_one_the_paper_baseline():
    spec = parse_spec(_doc(PEER))
    peer = spec.comparison_peer()
    assert (peer.m, peer.observer.iota, peer.controller.rho) == (2, 0, 1)
    # (s² + a s + b)² = s⁴ + 2a s³ + (a² + 2b) s² + 2ab s + b² with a = 2·0.8·450 = 720, b = 450² = 202500
    assert coefficients(peer.observer.poles) == (1440, 923400, 291600000, 41006250000)
    assert coefficients(peer.controller.poles) == (270, 22500)
    assert derive(spec).baseline().spec.m == 2 and derive(spec).compared_with_tuned_peer
    plain = parse_spec(_doc())
    assert plain.comparison is None and plain.comparison_peer() == plain.linear_baseline()
    assert not derive(plain).compared_with_tuned_peer


@pytest.mark.parametrize(
    "change, field",
    [
        ({"kind": "paper"}, "comparison.kind"),
        ({"disturbance_order": 0}, "comparison.disturbance_order"),
        ({"extra": 1}, "comparison.extra"),
        ({"observer": {"poles": {"bandwidth": "450"}, "iota": "-2/11"}}, "comparison.observer.iota"),
        ({"controller": {"poles": {"bandwidth": "-1"}}}, "comparison.controller.poles.bandwidth"),
        ({"observer": {"gains": [1, 2, 3]}}, "comparison.observer.gains"),  # N = 4 gains for m = 2
    ],
)
def test_a_bad_comparison_table_is_one_error_naming_its_field(change, field):
    with pytest.raises(SpecError) as err:
        parse_spec(_doc({**PEER, **change}))
    assert str(err.value).startswith(field), str(err.value)


def test_the_robustness_section_runs_the_peer_and_says_which_peer_it_is():
    text = dumps(_doc(PEER))
    design = derive(parse_spec(tomllib.loads(text)))
    runs = plan(design, text, realisations=1, bits=(14,))
    (_, v1, p1), (_, v2, p2) = runs.points
    assert (v1, p1.spec.observer.iota, p1.spec.m) == ("design", Fraction(-2, 15), 3)
    assert (v2, p2.spec.observer.iota, p2.spec.m, p2.spec.observer.poles.bandwidth) == ("peer", 0, 2, 450)
    assert "tuned for this spec's sensor" in peer_words(design, "paper_gpic") and "tuned by rftc tune" in comparison_intro(design, "x")
    plain = derive(parse_spec(_doc()))
    assert "the paper's untuned gains" in peer_words(plain, "paper_gpic") and "the paper's untuned gains" in comparison_intro(plain, "x")
    (_, _, q), (_, _, r) = plan(plain, EXAMPLE.read_text(), realisations=1, bits=(14,)).points
    assert r.spec.m == q.spec.m == 3 and r.spec.observer.poles.bandwidth == q.spec.observer.poles.bandwidth == 120
