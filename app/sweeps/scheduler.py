"""``--scheduler``: the address of an existing Dask scheduler, checked before anything runs.

Only ``tcp://HOST:PORT`` is accepted (port 1..65535): Dask's other schemes need what rftc
does not set up (``tls://`` certificates, ``inproc://`` a scheduler in this very process,
``ucx://`` its library). Then one probe, bounded in time, before Dask is handed the address:
connect (``CONNECT_SECONDS``), and read the handshake a Dask scheduler sends as soon as a
client connects (an 8-byte length, then that many bytes, at most ``MAX_HANDSHAKE``; within
``HANDSHAKE_SECONDS``). A closed port, a host that does not answer, a server that accepts
and stays silent, or one that sends anything else is exit 2 naming the address and what
happened, within those bounds: Dask itself would retry for 30 s, wait for ever on a silent
server, and try to allocate the length a garbage header states (3 EiB).
"""

from __future__ import annotations

import re
import socket
import struct
import time

from rftc.designer.errors import SpecError

CONNECT_SECONDS = 5.0
HANDSHAKE_SECONDS = 5.0
#: A scheduler's handshake is a few hundred bytes of msgpack.
MAX_HANDSHAKE = 1 << 20
_ADDRESS = re.compile(r"tcp://(?P<host>\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9.-]+):(?P<port>[0-9]{1,5})")


def parse_scheduler(address: str) -> tuple[str, int]:
    """(host, port) of ``tcp://HOST:PORT``; SpecError for anything else."""
    match = _ADDRESS.fullmatch(address)
    if match is None or not 1 <= int(match["port"]) <= 65535:
        raise SpecError("--scheduler", "must be tcp://HOST:PORT with a port in 1..65535 (an existing Dask scheduler)", address)
    return match["host"].strip("[]"), int(match["port"])


def _read_exactly(sock: socket.socket, count: int, deadline: float) -> bytes:
    chunks, got = [], 0
    while got < count:
        left = deadline - time.monotonic()
        if left <= 0:
            raise TimeoutError
        sock.settimeout(left)
        chunk = sock.recv(min(count - got, 1 << 16))
        if not chunk:
            raise ConnectionError("the server closed the connection")
        chunks.append(chunk)
        got += len(chunk)
    return b"".join(chunks)


def probe_scheduler(address: str) -> None:
    """SpecError unless a Dask scheduler answers at ``address`` within the bounds above."""
    host, port = parse_scheduler(address)
    try:
        sock = socket.create_connection((host, port), timeout=CONNECT_SECONDS)
    except (OSError, TimeoutError) as exc:
        raise SpecError("--scheduler", f"cannot connect ({getattr(exc, 'strerror', None) or exc or 'timed out'})", address) from None
    with sock:
        deadline = time.monotonic() + HANDSHAKE_SECONDS
        try:
            (length,) = struct.unpack("Q", _read_exactly(sock, 8, deadline))
            if not 0 < length <= MAX_HANDSHAKE:
                raise SpecError("--scheduler", f"is not a Dask scheduler (its first message claims {length} bytes)", address)
            _read_exactly(sock, length, deadline)
        except TimeoutError:
            raise SpecError("--scheduler", f"is not a Dask scheduler (no handshake within {HANDSHAKE_SECONDS:g} s)", address) from None
        except OSError as exc:
            raise SpecError("--scheduler", f"is not a Dask scheduler ({exc.strerror or exc})", address) from None
