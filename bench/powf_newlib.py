"""Which powf calls differ between newlib (on the Cortex-M boards) and glibc (the host), and by how much.

Run: python bench/powf_newlib.py [--samples K]    (needs the ARM toolchain and QEMU)

The float build of the paper's design is replayed free-running on the host (the
reference run's y_k, r_k of experiment 1, as ``rftc verify`` replays them) with its powf
calls logged: the call site (the observer's t = |e|^ι, the law's |d|^ρ1 and |d|^ρ2), x,
the power and glibc's result. The same (x, power) pairs are evaluated by newlib's powf on
each Cortex-M board (compiled into a program with glibc's results, which prints the calls
whose bits differ). Printed: per board and call site, how many calls differ, by how many
ulp, and over which x.
"""

from __future__ import annotations

import argparse
import collections
import dataclasses
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from rftc.designer.codegen import generate_files
from rftc.designer.design import derive
from rftc.designer.spec.model import load_spec
from rftc.designer.targets.cortex_m4f.target import BOARDS
from rftc.verification.experiments import ideal_sensor, paper_experiment, run_experiment
from rftc.verification.harness.build import build_library, law_after_observe
from rftc.verification.harness.loop import replay
from rftc.verification.pil.board import compile_unit, run_tool, write_target_files

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "paper-manipulator.toml"

_LOG = r"""
#undef powf
float powf(float, float);
#define RFTC_LOG_MAX 400000
float rftc_log_x[RFTC_LOG_MAX], rftc_log_a[RFTC_LOG_MAX], rftc_log_v[RFTC_LOG_MAX];
long rftc_log_n;
float rftc_log_powf(float x, float a)
{
    float v = powf(x, a);
    if (rftc_log_n < RFTC_LOG_MAX) { rftc_log_x[rftc_log_n] = x; rftc_log_a[rftc_log_n] = a; rftc_log_v[rftc_log_n] = v; ++rftc_log_n; }
    return v;
}
"""

_BOARD_MAIN = r"""#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>
#define K @K@
static const uint32_t X[K] = {@X@};
static const uint32_t A[K] = {@A@};
static const uint32_t V[K] = {@V@};
int main(void)
{
    long k, differ = 0;
    for (k = 0; k < K; ++k) {
        float x, a, v;
        uint32_t w;
        memcpy(&x, &X[k], 4);
        memcpy(&a, &A[k], 4);
        v = powf(x, a);
        memcpy(&w, &v, 4);
        if (w != V[k]) { printf("d %ld %08lx\n", k, (unsigned long)w); ++differ; }
    }
    printf("done %ld\n", differ);
    return 0;
}
"""


def host_calls(samples: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    spec = load_spec(EXAMPLE)
    design = derive(ideal_sensor(dataclasses.replace(spec, codegen=dataclasses.replace(spec.codegen, scalar="float"))))
    exp = dataclasses.replace(paper_experiment(design.spec, 1), duration=samples * design.spec.ts)
    ref = run_experiment(design, exp)
    files = generate_files(design)
    head = "#include <math.h>\n"
    files["paper.c"] = files["paper.c"].replace(head, head + "#define powf rftc_log_powf\nfloat rftc_log_powf(float, float);\n", 1) + _LOG
    with tempfile.TemporaryDirectory() as tmp:
        for name, text in files.items():
            (Path(tmp) / name).write_text(text)
        lib = build_library(Path(tmp), design.name, law_after_observe=law_after_observe(design))
    replay(lib, ref.y, ref.r)
    n = int(__import__("ctypes").c_long.in_dll(lib.lib, "rftc_log_n").value)
    arrays = [np.ctypeslib.as_array((__import__("ctypes").c_float * 400000).in_dll(lib.lib, f"rftc_log_{c}"))[:n].copy() for c in "xav"]
    return arrays[0], arrays[1], arrays[2]


def board_differences(board_name: str, x: np.ndarray, a: np.ndarray, v: np.ndarray) -> dict[int, int]:
    board = BOARDS[board_name]
    words = [", ".join(f"0x{w:08x}u" for w in arr.view(np.uint32)) for arr in (x, a, v)]
    main = _BOARD_MAIN.replace("@K@", str(x.size)).replace("@X@", words[0]).replace("@A@", words[1]).replace("@V@", words[2])
    spec = load_spec(EXAMPLE)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        write_target_files(derive(spec), board, folder, None)
        (folder / "powf_main.c").write_text(main)
        for unit in ("powf_main.c", "startup.c"):
            compile_unit(board, folder, unit)
        run_tool([board.cc, *board.cpu_flags, "powf_main.o", "startup.o", *board.ldflags, "-lm", "-o", "p.elf"], folder)
        out = subprocess.run([*board.qemu_run, str(folder / "p.elf")], capture_output=True, text=True, check=True, timeout=3600).stdout
    return {int(line.split()[1]): int(line.split()[2], 16) for line in out.splitlines() if line.startswith("d ")}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=20000)
    args = parser.parse_args()
    x, a, v = host_calls(args.samples)
    powers = collections.Counter(round(float(p), 6) for p in a)
    print(f"# {x.size} powf calls over {args.samples} samples of the free-running float replay; powers {dict(powers)}")
    for board in BOARDS:
        diff = board_differences(board, x, a, v)
        print(f"\n## {board}: {len(diff)} of {x.size} calls differ from glibc")
        by_power: dict[float, list[tuple[int, int]]] = collections.defaultdict(list)
        for k, w in diff.items():
            ulp = int(np.int64(w) - np.int64(v[k : k + 1].view(np.uint32)[0]))
            by_power[round(float(a[k]), 6)].append((k, ulp))
        for power, items in sorted(by_power.items()):
            ks = np.array([k for k, _ in items])
            ulps = collections.Counter(u for _, u in items)
            print(
                f"  power {power}: {len(items)} of {powers[power]} calls; ulp {dict(sorted(ulps.items()))}; "
                f"x in [{x[ks].min():.3g}, {x[ks].max():.3g}] (all calls: [{x[np.isclose(a, power, rtol=1e-5)].min():.3g}, {x[np.isclose(a, power, rtol=1e-5)].max():.3g}])"
            )
    sys.stdout.flush()


if __name__ == "__main__":
    main()
