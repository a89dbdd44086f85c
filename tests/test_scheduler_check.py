"""``--scheduler`` anything but a Dask scheduler is exit 2, quickly (issue 27): a malformed
address at once, a closed port, a silent server or one sending garbage within the probe's
bounds. Before: exit 3 after a 30 s wait, a hang, or Dask trying to allocate 3 EiB. Only
loopback addresses are used."""

from __future__ import annotations

import socket
import threading
import time

import pytest
from conftest import EXAMPLE

from rftc.cli import main
from rftc.sweeps.scheduler import CONNECT_SECONDS, HANDSHAKE_SECONDS


def _sweep(tmp_path, address: str) -> list[str]:
    return ["sweep", str(EXAMPLE), "--vary", "rig.duration=1", "--scheduler", address, "-o", str(tmp_path / "out")]


@pytest.mark.parametrize(
    "address",
    [
        "tcp://127.0.0.1:99999",
        "tcp://127.0.0.1:0",
        "tcp://",
        "http://127.0.0.1:8786",
        "tls://127.0.0.1:8786",
        "inproc://x",
        "",
        "127.0.0.1:8786",
        "tcp://127.0.0.1:8786/x",
    ],
)
def test_a_malformed_address_is_exit_2_at_once(tmp_path, capsys, address):
    assert main(_sweep(tmp_path, address)) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--scheduler: must be tcp://HOST:PORT" in err, err
    assert not (tmp_path / "out").exists()


def test_a_closed_port_is_exit_2(tmp_path, capsys):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    assert main(_sweep(tmp_path, f"tcp://127.0.0.1:{port}")) == 2
    assert "cannot connect" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


class _Server:
    """A loopback server that accepts and then sends ``reply`` (nothing: stays silent)."""

    def __init__(self, reply: bytes) -> None:
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen()
        self.port = self.sock.getsockname()[1]
        self.reply, self.held = reply, []
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self) -> None:
        while True:
            try:
                conn, _ = self.sock.accept()
            except OSError:
                return
            self.held.append(conn)
            if self.reply:
                conn.sendall(self.reply)

    def close(self) -> None:
        self.sock.close()
        for c in self.held:
            c.close()


@pytest.mark.parametrize(
    ("reply", "words"),
    [
        (b"", "no handshake within"),
        (b"\xff" * 64, "its first message claims 18446744073709551615 bytes"),
        (b"HTTP/1.1 200 OK\r\n\r\n", "its first message claims"),
    ],
)
def test_a_server_that_is_not_a_scheduler_is_exit_2_within_the_bounds(tmp_path, capsys, reply, words):
    from rftc.designer.errors import SpecError
    from rftc.sweeps.scheduler import probe_scheduler

    server = _Server(reply)
    try:
        # bounded, not a hang: the probe alone (wall clock, on a loaded machine: a wide margin)
        start = time.monotonic()
        with pytest.raises(SpecError):
            probe_scheduler(f"tcp://127.0.0.1:{server.port}")
        assert time.monotonic() - start < CONNECT_SECONDS + HANDSHAKE_SECONDS + 10
        assert main(_sweep(tmp_path, f"tcp://127.0.0.1:{server.port}")) == 2
    finally:
        server.close()
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and words in err, err
    assert not (tmp_path / "out").exists()


def test_a_real_scheduler_passes_the_probe():
    from distributed import LocalCluster

    from rftc.sweeps.scheduler import probe_scheduler

    with LocalCluster(n_workers=0, processes=True, scheduler_kwargs={"host": "127.0.0.1"}, dashboard_address=":0") as cluster:
        probe_scheduler(cluster.scheduler_address)  # raises SpecError if it did not answer as a scheduler does
