"""``-o`` anywhere a user can write, exit 2 with one line everywhere else (issue 14, item 2),
and the standard streams and ``rftc new`` paths of item 8.

Permission cases must be able to fail as root too: the writer then runs in a forked child
that drops to ``nobody`` (tests/cli_process.py); mounts and ``chattr +i`` need root and
skip elsewhere with the reason.
"""

from __future__ import annotations

import os
import resource
import shutil
import signal
import subprocess
import tempfile
from pathlib import Path

import pytest
from cli_process import RFTC, leftovers, owned_by_unprivileged, remount, run_unprivileged, snapshot, tmpfs
from hang_guard import HANG_S
from spec_docs import EXAMPLE, minimal_doc, write

from rftc.cli import main


def _spec(folder: Path, bandwidth: int = 40) -> Path:
    doc = minimal_doc()
    doc["name"] = "paper"
    doc["observer"]["poles"] = {"bandwidth": bandwidth}
    return write(doc, folder / f"s{bandwidth}.toml")


def _one_line(err: str, *words: str) -> None:
    assert err.count("\n") == 1 and "Traceback" not in err and "internal error" not in err, err
    for word in words:
        assert word in err, err


@pytest.fixture
def shared_tmp():
    """A folder every user may enter (pytest's own tmp_path is private to root)."""
    folder = Path(tempfile.mkdtemp(prefix="rftc-io-", dir="/tmp"))
    folder.chmod(0o755)
    yield folder
    for dirpath, dirnames, _ in os.walk(folder):
        for d in dirnames:
            os.chmod(Path(dirpath) / d, 0o755)
    shutil.rmtree(folder, ignore_errors=True)


def test_dot_in_a_writable_folder_whose_parent_is_not_writable(shared_tmp):
    from rftc.cli import main as warm

    assert warm(["generate", str(EXAMPLE), "-o", str(shared_tmp / "warm")]) == 0  # imports before setuid
    parent = shared_tmp / "locked"
    work = parent / "work"
    work.mkdir(parents=True)
    owned_by_unprivileged(work)
    spec = shutil.copy(EXAMPLE, work / "spec.toml")
    os.chmod(spec, 0o644)
    parent.chmod(0o555)
    before = sorted(os.listdir(parent))
    for _ in range(2):  # a new set, then a set over the old one
        code, err = run_unprivileged(["generate", "spec.toml", "-o", "."], work)
        assert code == 0, err
        assert before == sorted(os.listdir(parent))  # the parent was never written
    assert {"paper.c", "paper.h", "Makefile"} <= set(os.listdir(work)) and leftovers(work) == []


def test_a_folder_the_user_cannot_write_is_exit_2_and_nothing_is_created(shared_tmp):
    from rftc.cli import main as warm

    assert warm(["generate", str(EXAMPLE), "-o", str(shared_tmp / "warm")]) == 0
    locked = shared_tmp / "locked"
    locked.mkdir()
    spec = shutil.copy(EXAMPLE, shared_tmp / "spec.toml")
    os.chmod(spec, 0o644)
    locked.chmod(0o555)
    for target, words in ((locked, ["cannot be written", "not writable by this user"]), (locked / "new" / "deeper", ["cannot be created in", "not writable"])):
        code, err = run_unprivileged(["generate", str(spec), "-o", str(target)], shared_tmp)
        assert code == 2
        _one_line(err, "--output", str(target), *words)
    assert os.listdir(locked) == []


def test_a_mount_point_as_dir_works(tmp_path):
    out = tmp_path / "volume"
    with tmpfs(out, "size=1m"):
        assert main(["generate", str(_spec(tmp_path, 40)), "-o", str(out)]) == 0
        assert main(["generate", str(_spec(tmp_path, 50)), "-o", str(out)]) == 0  # before: EXDEV, exit 3
        assert snapshot(out) == _made(_spec(tmp_path, 50), tmp_path / "ref") and leftovers(out) == []


def _made(spec: Path, folder: Path) -> dict[str, bytes]:
    assert main(["generate", str(spec), "-o", str(folder)]) == 0
    return snapshot(folder)


def test_a_read_only_mount_is_exit_2_and_unchanged(tmp_path, capsys):
    mount = tmp_path / "ro"
    with tmpfs(mount, "size=1m"):
        old = _made(_spec(tmp_path, 40), mount / "out")
        remount(mount, "ro")
        capsys.readouterr()
        for target in (mount / "out", mount / "new"):
            assert main(["generate", str(_spec(tmp_path, 50)), "-o", str(target)]) == 2
            _one_line(capsys.readouterr().err, str(target), "read-only file system")
        assert snapshot(mount / "out") == old and sorted(os.listdir(mount)) == ["out"]


def test_an_immutable_folder_is_exit_2_and_unchanged(tmp_path, capsys):
    out = tmp_path / "out"
    old = _made(_spec(tmp_path, 40), out)
    if os.geteuid() != 0 or subprocess.run(["chattr", "+i", str(out)], capture_output=True).returncode != 0:
        pytest.skip("chattr +i needs root and a file system that supports it")
    try:
        capsys.readouterr()
        assert main(["generate", str(_spec(tmp_path, 50)), "-o", str(out)]) == 2
        _one_line(capsys.readouterr().err, str(out), "cannot be written")
        assert snapshot(out) == old and leftovers(out) == []
    finally:
        subprocess.run(["chattr", "-i", str(out)], check=True)


def test_a_full_disk_is_exit_2_and_leaves_the_old_set(tmp_path, capsys):
    mount = tmp_path / "small"
    with tmpfs(mount, "size=256k"):
        out = mount / "out"
        old = _made(_spec(tmp_path, 40), out)
        with (mount / "filler").open("wb", buffering=0) as filler:  # fill the disk to the last block
            try:
                while True:
                    filler.write(b"\0" * 4096)
            except OSError:
                pass
        capsys.readouterr()
        for target in (out, mount / "new"):
            assert main(["generate", str(_spec(tmp_path, 50)), "-o", str(target)]) == 2
            _one_line(capsys.readouterr().err, str(target), "No space left on device")
        assert snapshot(out) == old and leftovers(out) == [] and sorted(os.listdir(mount)) == ["filler", "out"]
        (mount / "filler").unlink()
        assert main(["generate", str(_spec(tmp_path, 50)), "-o", str(out)]) == 0


def test_a_file_size_limit_is_exit_2_and_leaves_the_old_set(tmp_path):
    """The same failure of a write as a full disk, for any user: RLIMIT_FSIZE (EFBIG)."""
    out = tmp_path / "out"
    old = _made(_spec(tmp_path, 40), out)

    def limit() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a failed write, not a killed process
        resource.setrlimit(resource.RLIMIT_FSIZE, (1024, 1024))

    done = subprocess.run([*RFTC, "generate", str(_spec(tmp_path, 50)), "-o", str(out)], preexec_fn=limit, capture_output=True, text=True, timeout=HANG_S)
    assert done.returncode == 2
    _one_line(done.stderr, str(out), "File too large")
    assert snapshot(out) == old and leftovers(out) == []


@pytest.mark.parametrize(
    ("make", "arg", "words"),
    [
        (lambda d: (d / "f").write_text("x"), "f/sub", ["is inside f, which is a file"]),
        (lambda d: (d / "link").symlink_to(d / "missing" / "deep"), "link", ["symbolic link to a missing folder", "create that folder first"]),
        (lambda d: (d / "link").symlink_to(d / "missing"), "link/sub", ["symbolic link to a missing folder"]),
        (lambda d: None, "", ["must not be empty"]),
        (lambda d: (d / "f").write_text("x"), "f", ["must be a folder, not a file"]),
    ],
)
def test_unusable_dirs_are_exit_2_and_nothing_is_created(tmp_path, monkeypatch, capsys, make, arg, words):
    (tmp_path / "specs").mkdir()
    spec = _spec(tmp_path / "specs")
    work = tmp_path / "work"
    work.mkdir()
    make(work)
    before = snapshot(work), sorted(os.listdir(work))
    monkeypatch.chdir(work)
    assert main(["generate", str(spec), "-o", arg]) == 2
    _one_line(capsys.readouterr().err, "--output", *words)
    assert (snapshot(work), sorted(os.listdir(work))) == before


def test_a_symlink_to_a_folder_as_dir_writes_into_that_folder(tmp_path):
    real = tmp_path / "real"
    real.mkdir()
    (tmp_path / "link").symlink_to(real)
    assert main(["generate", str(_spec(tmp_path)), "-o", str(tmp_path / "link")]) == 0
    assert (tmp_path / "link").is_symlink() and (real / "paper.c").is_file() and leftovers(real) == []


def test_build_refuses_an_unusable_dir_before_the_long_steps(tmp_path, capsys):
    (tmp_path / "f").write_text("x")
    assert main(["build", str(EXAMPLE), "-o", str(tmp_path / "f" / "sub")]) == 2
    captured = capsys.readouterr()
    _one_line(captured.err, "is inside")
    assert "[1/4]" not in captured.err  # refused before the first step ran


@pytest.mark.slow
def test_json_into_a_pipe_the_reader_closed_is_quiet(tmp_path):
    """``rftc design --json | head -1``: the reader may stop early; before, exit 3."""
    for args in (["design", "--json", str(EXAMPLE)], ["design", str(EXAMPLE)], ["--help"]):
        proc = subprocess.Popen([*RFTC, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        assert proc.stdout is not None and proc.stderr is not None
        proc.stdout.close()  # closed before rftc writes: its first write meets EPIPE
        assert proc.wait(timeout=HANG_S) == 0
        assert proc.stderr.read() == b""


def test_output_to_a_full_device_is_exit_2_with_one_line():
    with open("/dev/full", "w") as full:
        done = subprocess.run([*RFTC, "design", "--json", str(EXAMPLE)], stdout=full, stderr=subprocess.PIPE, text=True, timeout=HANG_S)
    assert done.returncode == 2
    _one_line(done.stderr, "rftc design: stdout: cannot be written (No space left on device)")


@pytest.mark.parametrize("path", ["/proc/x.toml", "/proc/self/x.toml"])
def test_new_where_no_file_can_be_made_is_exit_2(capsys, path):
    assert main(["new", path]) == 2
    _one_line(capsys.readouterr().err, "rftc new: PATH: cannot be written", path)


def test_new_in_a_folder_the_user_cannot_write_is_exit_2(shared_tmp):
    from rftc.cli import main as warm

    assert warm(["new", str(shared_tmp / "warm.toml")]) == 0
    locked = shared_tmp / "locked"
    locked.mkdir()
    locked.chmod(0o555)
    code, err = run_unprivileged(["new", str(locked / "x.toml")], shared_tmp)
    assert code == 2
    _one_line(err, "PATH: cannot be written", "Permission denied")
    assert os.listdir(locked) == []
