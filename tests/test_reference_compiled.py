"""The compiled reference loop (CasADi's C of the step) against CasADi's VM, bit for bit.

The VM is the second method: the same SX instruction list, evaluated by CasADi itself.
Every run below is compared whole (state, estimate, measurement, input), including a run
that diverges to 1e17, stopped runs, delayed and noisy sensors, and each scheme.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest
from conftest import EXAMPLE
from spec_docs import minimal_doc

from rftc.designer.design import derive
from rftc.designer.rigs.sensors import EncoderSensor, NoiseSensor
from rftc.designer.spec.model import parse_spec
from rftc.pipeline import certified_design
from rftc.verification.experiments import paper_experiment, reference_key, run_experiment, with_sensor
from rftc.verification.reference import compiled as reference_c
from rftc.verification.reference.loop import CHUNK, STOP_CHECK
from rftc.verification.studies import finite_time, suite
from rftc.verification.studies.chain import chain_run
from rftc.verification.studies.chain import reference_key as chain_key
from rftc.verification.studies.metrics import shows_instability

FIELDS = ("x", "xhat", "y", "u", "output")


@pytest.fixture(scope="module")
def paper():
    return certified_design(EXAMPLE)


@pytest.fixture(autouse=True)
def _compile_every_run(monkeypatch):
    monkeypatch.setattr(reference_c, "COMPILE_FROM", 0)  # a short run would stay on the VM


def _both(monkeypatch, run):
    """(VM run, compiled run) of ``run()``; the second ran compiled."""
    monkeypatch.setenv(reference_c.ENGINE_ENV, "vm")
    before = set(reference_c._COMPILES)
    vm = run()
    assert set(reference_c._COMPILES) == before  # the VM run compiled nothing
    monkeypatch.delenv(reference_c.ENGINE_ENV)
    calls = []
    real = reference_c.CompiledLoop.run
    monkeypatch.setattr(reference_c.CompiledLoop, "run", lambda self, *a: calls.append(1) or real(self, *a))
    compiled = run()
    assert calls  # it did run compiled
    return vm, compiled


def _same(a, b) -> bool:
    return all(getattr(a, f).shape == getattr(b, f).shape and np.array_equal(getattr(a, f), getattr(b, f), equal_nan=True) for f in FIELDS)


def _sensor(design, sensor):
    return derive(with_sensor(design.spec, sensor))


SENSORS = {
    "ideal": None,
    "encoder 14 bits, offset, delay 2": EncoderSensor(14, Fraction(3, 10), delay=2),
    "noisy encoder": EncoderSensor(12, sigma=Fraction(1, 10**4), seed=3),
    "noise, delay 1": NoiseSensor(Fraction(1, 10**3), seed=7, delay=1),
}


@pytest.mark.slow
@pytest.mark.parametrize("sensor", SENSORS, ids=list(SENSORS))
@pytest.mark.parametrize("which", ["design", "baseline"])
def test_compiled_runs_are_the_vm_runs_bit_for_bit_on_the_manipulator(monkeypatch, paper, which, sensor):
    d = paper if which == "design" else paper.baseline()
    if SENSORS[sensor] is not None:
        d = _sensor(d, SENSORS[sensor])
    exp = paper_experiment(d.spec, 2)  # the load switches on and off mid-run
    vm, c = _both(monkeypatch, lambda: run_experiment(d, exp))
    assert vm.t.size == exp.duration / d.spec.ts and _same(vm, c)
    assert np.ptp(c.u) > 0  # a run that did something


def test_a_diverging_run_is_the_same_to_the_last_bit(monkeypatch, paper):
    exp = paper_experiment(paper.spec, 3, Fraction(40))  # far outside the stable interval
    vm, c = _both(monkeypatch, lambda: run_experiment(paper, exp))
    assert np.abs(c.x).max() > 1e15 and _same(vm, c)


def test_a_stopped_run_stops_at_the_same_block(monkeypatch, paper):
    exp = paper_experiment(paper.spec, 3, Fraction(40))
    criteria = (exp.band_window, exp.amplitude_model, exp.channel)
    seen: list[tuple[int, int]] = []

    def run():
        def stop(block) -> bool:
            seen.append((round(block.t[0] / float(paper.spec.ts)), block.t.size))
            return shows_instability(block, *criteria)

        return run_experiment(paper, exp, stop=stop)

    vm, c = _both(monkeypatch, run)
    half = len(seen) // 2
    assert seen[:half] == seen[half:] and all(size == STOP_CHECK * CHUNK for _, size in seen[:-1])
    assert c.t.size < exp.duration / paper.spec.ts and _same(vm, c)


def _chain_design(n: int, m: int, **changes):
    doc = minimal_doc(n, m)
    for section, values in changes.items():
        doc.setdefault(section, {}).update(values)
    return derive(parse_spec(doc))


@pytest.mark.parametrize(
    "n, m, changes",
    [
        (2, 1, {}),
        (3, 2, {"codegen": {"scheme": "rk4"}}),
        (2, 2, {"codegen": {"scheme": "implicit"}}),
        (1, 1, {"controller": {"u_min": -2, "u_max": 2}}),
    ],
    ids=["n2 m1 euler", "n3 m2 rk4", "n2 m2 implicit", "n1 m1 saturated"],
)
def test_compiled_runs_are_the_vm_runs_on_the_exact_chain(monkeypatch, n, m, changes):
    d = _chain_design(n, m, **changes)
    vm, c = _both(monkeypatch, lambda: chain_run(d, duration=0.5).trajectory)
    assert _same(vm, c)


def test_the_vm_switch_and_a_missing_compiler_fall_back_to_the_vm(monkeypatch, paper):
    key = reference_key(paper, paper_experiment(paper.spec, 1))
    assert reference_c.compiled_loop(*key) is not None
    monkeypatch.setenv(reference_c.ENGINE_ENV, "vm")
    assert reference_c.compiled_loop(*key) is None
    monkeypatch.delenv(reference_c.ENGINE_ENV)
    monkeypatch.setattr(reference_c, "find_compiler", lambda: None)
    assert reference_c.compiled_loop(*key) is None


def test_the_build_precompiles_every_loop_its_runs_use_more_than_once(paper):
    # The build compiles reference_keys() in the background; a loop run more than once but
    # not among them would compile in each worker that runs it. Every task's (design, experiment):
    tasks = suite.suite_tasks(paper)
    runs: dict[object, int] = {}
    for task in tasks.comparisons + tasks.sweep:
        _key, _title, design, baseline, exp = task.args
        for d in (design, baseline):
            runs[reference_key(d, exp)] = runs.get(reference_key(d, exp), 0) + 1
    for interval in tasks.intervals:
        (design,) = interval.args
        for f in (Fraction(1, 10), Fraction(7)):  # a bisection's probes
            key = reference_key(design, paper_experiment(design.spec, 3, f))
            runs[key] = runs.get(key, 0) + 1
    assert {k for k, n in runs.items() if n > 1} == suite.reference_keys(paper)
    assert all(n == 1 for k, n in runs.items() if k not in suite.reference_keys(paper))  # the encoder's runs
    chain = {chain_key(d) for d in (paper, paper.baseline())}
    chain |= {chain_key(finite_time.at_period(d, d.spec.ts / 2)) for d in (paper, paper.baseline())}
    assert chain == finite_time.reference_keys(paper)


def test_a_single_short_run_stays_on_the_vm_and_a_second_compiles(monkeypatch, paper):
    # rftc verify runs each structure once, for 6e4 samples: a compile would cost more than it saves
    monkeypatch.setattr(reference_c, "COMPILE_FROM", 200_000)
    monkeypatch.setattr(reference_c, "_COMPILES", {})
    monkeypatch.setattr(reference_c, "_VM_RUNS", set())
    exp = paper_experiment(paper.spec, 1)
    key = reference_key(paper, exp)
    first = run_experiment(paper, exp)
    assert key not in reference_c._COMPILES
    second = run_experiment(paper, exp)
    assert key in reference_c._COMPILES and _same(first, second)
    long = reference_key(paper.baseline(), exp)
    assert reference_c.compiled_loop(*long, samples=200_000) is not None  # a long first run compiles at once
