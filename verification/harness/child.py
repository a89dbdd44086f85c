"""The C under test runs in forked child processes with a time limit, never in rftc's own.

``rftc verify --c-dir`` compiles and runs C it is handed. Loaded into the verifying
process, a NULL write in ``NAME_step`` ended rftc with 139 and no line, ``abort()`` with
134, an endless loop hung it. Here each check that calls the C forks a child for it: the
child loads the shared object (its constructors run there), makes the calls, writes the
result into a memfd and its length into a pipe; the parent waits until the child has used
its CPU time limit or, as a backstop, until a wall-clock limit far beyond it, then kills the
child's process group. A child that dies by a signal, ends the process itself or runs out
of time becomes one ``CheckFailed`` naming the check, the reason and which limit ran out (exit 1).

The limit counts CPU time, not wall time: on a busy machine (a load average of ~30 on 2
cores) a child starved of the CPU ran out of a wall-clock limit it would never have
reached on its own. The CPU time is that of the child and of everything it started (its
threads, the processes it waited for, and those still running: a QEMU board, a compiler),
read from /proc every ``_POLL`` seconds; the child also has RLIMIT_CPU a little above the
limit, in case the parent itself is starved. A child that uses no CPU (it sleeps, blocks
on a read, or is stopped) is caught by the wall-clock backstop, ``wall_backstop``:
WALL_FACTOR times the CPU limit, never less than WALL_MIN_SECONDS.

This contains accidents, not an attacker: the child is rftc's own user with its files and
network, and whatever the C does before it crashes (a constructor calling ``system()``)
it does. Only verify C you trust (README, "rftc verify").

A fork, not a fresh interpreter: the child starts with the reference's arrays and CasADi
already in memory, so nothing is pickled on the way in and nothing is imported again
(about 2.5 ms of CPU per fork, against ~0.5 s for an interpreter that imports numpy and
CasADi); only the result comes back pickled.
"""

from __future__ import annotations

import contextlib
import faulthandler
import gc
import math
import mmap
import os
import pickle
import resource
import select
import signal
import struct
import tempfile
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TypeVar

from rftc.designer.errors import CheckFailed
from rftc.verification.harness.build import CLibrary, compile_library
from rftc.verification.harness.driver import Setup
from rftc.verification.plants.model import PlantModel

T = TypeVar("T")

#: The default (CPU) time limit of one check's run of the C: BASE_SECONDS plus SECONDS_PER_SAMPLE
#: per sample of the experiment. rftc's own C runs the paper's 60 000-sample closed loop
#: in ~0.04 s (1.5e6 samples/s, plant included), so the default of 16 s leaves a factor of
#: ~400 for slower C, a loaded machine and the Python around the calls.
BASE_SECONDS = 10.0
SECONDS_PER_SAMPLE = 1e-4
#: The wall-clock backstop of a child that uses no CPU: WALL_FACTOR times its CPU limit, and
#: never less than WALL_MIN_SECONDS (what a starved child could need at a load of ~30 on 2 cores
#: and more: the CPU limit catches a child that computes; this only one that sleeps or blocks).
WALL_FACTOR = 20.0
WALL_MIN_SECONDS = 300.0
_HEADER = struct.Struct("<Q")  # the length of the pickled result, sent once it is written
_ALIGN = 64  # bytes: each array of the result starts on a cache line
_POLL = 0.1  # s between looks at a child that has closed nothing yet
_EXIT_PICKLE_FAILED = 70
_TICKS = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100  # /proc's clock ticks per second


def default_time_limit(samples: int) -> float:
    """The CPU time limit (s) of one run of the C over ``samples`` samples."""
    return BASE_SECONDS + SECONDS_PER_SAMPLE * samples


def wall_backstop(seconds: float) -> float:
    """The wall-clock limit (s) of a child whose CPU time limit is ``seconds``."""
    return max(WALL_FACTOR * seconds, WALL_MIN_SECONDS)


def run_in_child(label: str, seconds: float, fn: Callable[[], T], wall: float | None = None) -> T:
    """``fn()`` in a forked child; its result, or the exception it raised, comes back here.

    A child killed by a signal, ended early (``exit()`` in the C), that used more than
    ``seconds`` of CPU time, or still running after ``wall`` seconds of wall-clock time
    (default ``wall_backstop(seconds)``) is a CheckFailed: "<label> failed: <reason>".
    """
    wall = wall_backstop(seconds) if wall is None else wall
    result = _result_file()
    try:
        read, write = os.pipe()
        try:
            pid = os.fork()
        except OSError:
            os.close(read)
            os.close(write)
            raise
        if pid == 0:  # the child never returns into the caller
            os.close(read)
            _child(write, result, seconds, fn)
        os.close(write)
        with contextlib.suppress(OSError):  # the child does the same; whichever runs first
            os.setpgid(pid, pid)
        length, out = None, None
        try:
            length, out = _wait(read, pid, seconds, time.monotonic() + wall)
        finally:
            os.close(read)
            # Before the child is reaped its pid, and so its group's id, cannot be reused: the
            # kill reaches the child (out of time) and whatever the C started, nothing else.
            _kill_group(pid)
            _, status = os.waitpid(pid, 0)
        if out == "cpu" or (os.WIFSIGNALED(status) and os.WTERMSIG(status) == signal.SIGXCPU):  # RLIMIT_CPU
            raise CheckFailed(f"{label} failed: the C used more than its CPU time limit of {seconds:g} s and was stopped (--time-limit sets it)")
        if out == "wall":
            raise CheckFailed(
                f"{label} failed: the C did not finish within the wall-clock limit of {wall:g} s and was stopped "
                f"(it used less than its CPU time limit of {seconds:g} s: it slept, waited or was stopped)"
            )
        if length is not None and os.WIFEXITED(status) and os.WEXITSTATUS(status) == 0:
            try:
                ok, value = _unpack(result, length)
            except (pickle.UnpicklingError, struct.error, ValueError, EOFError) as exc:  # the C wrote over them
                raise CheckFailed(f"{label} failed: the C's results came back unreadable ({exc})") from None
            if ok:
                return value  # type: ignore[no-any-return]
            raise value
        raise CheckFailed(f"{label} failed: {_reason(status)}")
    finally:
        os.close(result)


def _result_file() -> int:
    """A file in memory for the child's result: through a pipe, 64 KiB at a time, the 12 MB
    of a replay cost ~55 ms of CPU; written once into a memfd and mapped here, ~10 ms."""
    if hasattr(os, "memfd_create"):
        return os.memfd_create("rftc-c-child-result", os.MFD_CLOEXEC)
    fd, name = tempfile.mkstemp(prefix="rftc-c-child-")
    os.unlink(name)
    return fd


def _pack(outcome: object, fd: int) -> int:
    """Write ``outcome`` into ``fd``: the table of parts (their count and lengths), the pickle
    without its arrays, then each array's bytes (pickle's out-of-band buffers, so the arrays
    are copied once, straight from their memory), each part at an offset aligned to _ALIGN.
    Returns where the last part ends."""
    buffers: list[pickle.PickleBuffer] = []
    meta = pickle.dumps(outcome, protocol=5, buffer_callback=buffers.append)
    parts = [memoryview(meta), *(b.raw() for b in buffers)]
    table = struct.pack(f"<{len(parts) + 1}Q", len(parts), *(p.nbytes for p in parts))
    end = _write(fd, memoryview(table), 0)
    for part in parts:
        end = _write(fd, part, _aligned(end))
    return end


def _write(fd: int, data: memoryview, offset: int) -> int:
    done = 0
    while done < data.nbytes:
        done += os.pwrite(fd, data[done:], offset + done)
    return offset + done


def _aligned(offset: int) -> int:
    return -(-offset // _ALIGN) * _ALIGN


def _unpack(fd: int, length: int) -> tuple[bool, object]:
    """The outcome _pack wrote. The arrays are not copied: they are views of a private
    (copy-on-write) mapping of ``fd``, which lives as long as they do."""
    if os.fstat(fd).st_size < length:  # a mapping past the end would be SIGBUS on reading
        raise ValueError("cut short")
    mapped = memoryview(mmap.mmap(fd, length, access=mmap.ACCESS_COPY))
    (count,) = struct.unpack_from("<Q", mapped)
    sizes = struct.unpack_from(f"<{count}Q", mapped, 8)
    offset, parts = _aligned(8 * (count + 1)), []
    for size in sizes:
        parts.append(mapped[offset : offset + size])
        offset = _aligned(offset + size)
    return pickle.loads(parts[0], buffers=parts[1:])  # type: ignore[no-any-return]


def _child(write: int, result: int, seconds: float, fn: Callable[[], object]) -> None:
    code = _EXIT_PICKLE_FAILED
    try:
        os.setpgid(0, 0)  # its own group: a kill of the group reaches what the C starts
        resource.setrlimit(resource.RLIMIT_CORE, (0, 0))  # a crash leaves no core file behind
        _limit_cpu(seconds)
        faulthandler.disable()  # the C's crash is reported by the parent, without a Python dump
        gc.disable()  # a short life: a collection would only touch (and copy) the parent's pages
        os.dup2(2, 1)  # the C's printf goes to stderr, never into rftc's stdout (a table, --json)
        try:
            outcome: tuple[bool, object] = (True, fn())
        except BaseException as exc:  # noqa: BLE001 - every outcome goes back to the parent
            outcome = (False, exc)
        try:
            length = _pack(outcome, result)
        except Exception as exc:  # noqa: BLE001 - an exception that does not pickle: its text does
            length = _pack((False, RuntimeError(f"in the child: {outcome[1]!r}; {exc}")), result)
        os.write(write, _HEADER.pack(length))  # 8 bytes: written whole; the parent may read
        code = 0
    finally:
        os._exit(code)  # no atexit handlers, no interpreter shutdown: they belong to the parent


def _limit_cpu(seconds: float) -> None:
    """RLIMIT_CPU of the child (and of what it starts) a little above ``seconds``: SIGXCPU
    there, SIGKILL a second later. The parent's poll stops the child first; this is for a
    parent that is itself too starved to look in time."""
    soft = math.ceil(seconds) + 1
    _, hard = resource.getrlimit(resource.RLIMIT_CPU)
    if hard != resource.RLIM_INFINITY:
        soft = min(soft, hard)
        new_hard = hard if soft >= hard else min(hard, soft + 1)
    else:
        new_hard = soft + 1
    resource.setrlimit(resource.RLIMIT_CPU, (soft, new_hard))


def _wait(read: int, pid: int, seconds: float, deadline: float) -> tuple[int | None, str | None]:
    """(the length of the child's result, or None when it sent none; None when the child
    ended, else the limit that ran out first: "cpu", ``seconds`` of CPU time, or "wall", the
    monotonic ``deadline``). The child is left to be reaped."""
    data = b""
    while len(data) < _HEADER.size:
        out = _out_of_time(pid, seconds, deadline)
        if out:
            return None, out
        ready, _, _ = select.select([read], [], [], max(0.0, min(deadline - time.monotonic(), _POLL)))
        chunk = os.read(read, _HEADER.size - len(data)) if ready else None
        if chunk:
            data += chunk
        elif chunk == b"" or _ended(pid):  # every writer closed, or the child died while
            break  # something it forked holds the pipe
    while not _ended(pid):  # the result is in (or never will be): the child is about to end
        out = _out_of_time(pid, seconds, deadline)
        if out:
            return None, out
        time.sleep(0.002)
    return (_HEADER.unpack(data)[0] if len(data) == _HEADER.size else None), None


def _out_of_time(pid: int, seconds: float, deadline: float) -> str | None:
    if time.monotonic() >= deadline:
        return "wall"
    if cpu_seconds(pid) > seconds:
        return "cpu"
    return None


def cpu_seconds(pid: int) -> float:
    """CPU time (s, user + system) of process ``pid`` and its descendants: its threads, the
    children it has waited for, and those still running (each counted once: a child is in
    its parent's ``cutime`` only once it is reaped, and then no longer under /proc/PID/task).
    0 where /proc cannot be read (the process ended, or no /proc): the wall backstop holds."""
    ticks, seen, todo = 0, set(), [pid]
    while todo:
        p = todo.pop()
        if p in seen:
            continue
        seen.add(p)
        try:
            stat = Path(f"/proc/{p}/stat").read_bytes()
            fields = stat[stat.rindex(b")") + 2 :].split()
            ticks += sum(int(f) for f in fields[11:15])  # utime, stime, cutime, cstime
            for task in os.scandir(f"/proc/{p}/task"):
                with contextlib.suppress(OSError):
                    todo += [int(c) for c in Path(task.path, "children").read_bytes().split()]
        except (OSError, ValueError):
            continue
    return ticks / _TICKS


def _ended(pid: int) -> bool:
    """Whether the child has ended, without reaping it."""
    return os.waitid(os.P_PID, pid, os.WEXITED | os.WNOHANG | os.WNOWAIT) is not None


def _kill_group(pid: int) -> None:
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(pid, signal.SIGKILL)
    with contextlib.suppress(ProcessLookupError, ChildProcessError):
        os.kill(pid, signal.SIGKILL)  # when the child died before it made its group


def _reason(status: int) -> str:
    if os.WIFSIGNALED(status):
        number = os.WTERMSIG(status)
        name = signal.Signals(number).name if number in signal.valid_signals() else f"signal {number}"
        return f"the C was killed by {name} ({signal.strsignal(number) or 'unknown signal'})"
    if os.WIFEXITED(status) and os.WEXITSTATUS(status) == _EXIT_PICKLE_FAILED:
        return "the C's results could not be sent back from the child process"
    return f"the C ended the process with exit status {os.waitstatus_to_exitcode(status)} before the check finished"


@dataclass(frozen=True)
class IsolatedLibrary:
    """A compiled controller that is only ever loaded in children: what the driver reports
    of it (from one load, the check 'load'), and :meth:`call` for everything else."""

    path: Path
    prefix: str
    plant: PlantModel | None
    law_after_observe: bool
    setup: Setup  # run-time settings of a codegen.tunable build, made after every init
    seconds: float  # CPU time limit of one call (c_child.wall_backstop: its wall-clock limit)
    n: int
    m: int
    nx: int
    real: type
    layout_ok: bool

    def call(self, check: str, fn: Callable[[CLibrary], T]) -> T:
        """``fn(library)`` in a child that loads the library; ``check`` names it in an error."""
        return run_in_child(
            f"{self.prefix}: check '{check}'", self.seconds, lambda: fn(_load(self.path, self.prefix, self.plant, self.law_after_observe, self.setup))
        )


def _load(path: Path, prefix: str, plant: PlantModel | None, law_after_observe: bool, setup: Setup) -> CLibrary:
    return CLibrary(path, prefix, plant, law_after_observe, setup)


@contextlib.contextmanager
def isolated_library(
    c_dir: Path, prefix: str, plant: PlantModel | None, law_after_observe: bool, seconds: float, setup: Setup = ()
) -> Iterator[IsolatedLibrary]:
    """Compile ``c_dir/<prefix>.c`` (``cbuild.compile_library``) and learn its orders in a
    child; the shared object lives in a temporary folder until the block ends."""
    with tempfile.TemporaryDirectory(prefix="rftc-c-") as tmp:
        path = compile_library(c_dir, prefix, Path(tmp), plant, law_after_observe=law_after_observe, setup=setup)

        def facts(lib: CLibrary) -> tuple[int, int, int, type, bool]:
            return lib.n, lib.m, lib.nx, lib.real, lib.layout_ok

        n, m, nx, real, layout_ok = run_in_child(f"{prefix}: check 'load'", seconds, lambda: facts(_load(path, prefix, plant, law_after_observe, setup)))
        yield IsolatedLibrary(path, prefix, plant, law_after_observe, setup, seconds, n, m, nx, real, layout_ok)
