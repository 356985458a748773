"""Whether a ``--scheduler`` address can be used, checked before any work in at most about 15 s: it parses, and
a ``tcp://`` address sends Dask's handshake (:func:`probe_dask_handshake`, every read bounded in size and
time), a ``tls://`` one accepts a connection, an ``inproc://`` one names a listener of this process.  A
foreign server (silent, junk bytes, HTTP) is one line, never a hang or an allocation of what it announces.

Tested in: tests/test_scheduler.py::test_a_foreign_scheduler_is_refused_in_one_line_within_30_s
"""

from __future__ import annotations

import socket
import struct
import time

import msgpack
from distributed.comm import parse_address
from distributed.comm.inproc import global_manager as _inproc

from .cases import SweepError

__all__ = ["SchedulerError", "check_scheduler", "probe_dask_handshake", "HANDSHAKE_TIMEOUT_S"]


class SchedulerError(SweepError):
    """The scheduler address cannot be used (malformed, or no Dask scheduler there); names ``scheduler``."""

    #: the message names the command-line option ``--scheduler``, not a configuration field
    names_option = True


#: How long a scheduler has to send Dask's handshake once it accepted the connection [s].
HANDSHAKE_TIMEOUT_S = 10.0
#: The largest handshake message believed [bytes] (a real one is about a hundred).
_MAX_HANDSHAKE_BYTES = 1 << 16


class _NotDask(Exception):
    """The peer sent bytes that are not Dask's handshake."""


class _Silent(Exception):
    """The peer accepted the connection and sent nothing in time."""


class _Closed(Exception):
    """The peer closed the connection before a whole handshake."""


def _recv_exact(sock, n: int, deadline: float) -> bytes:
    buf = bytearray()
    while len(buf) < n:
        left = deadline - time.monotonic()
        if left <= 0:
            raise _Silent()
        sock.settimeout(left)
        try:
            chunk = sock.recv(min(n - len(buf), 65536))
        except socket.timeout:
            raise _Silent() from None
        except OSError:
            raise _Closed() from None
        if not chunk:
            raise _Closed()
        buf += chunk
    return bytes(buf)


def probe_dask_handshake(host: str, port: int, timeout_s: float = HANDSHAKE_TIMEOUT_S,
                         connect_timeout_s: float = 3.0) -> dict:
    """Connect to ``host:port`` and read the handshake a Dask server sends first on every connection (one
    frames message: its length, the frame count and lengths, a msgpack mapping with ``compression`` and
    ``python``), every size bounded (:data:`_MAX_HANDSHAKE_BYTES`) and the whole read within ``timeout_s``, so
    a silent listener, junk bytes or an HTTP server are told apart from a scheduler without allocating what
    they announce.  Returns the handshake; raises :class:`_Silent` (nothing in time), :class:`_Closed` (closed
    first), :class:`_NotDask` (other bytes) or :class:`OSError` (nothing accepts the connection)."""
    deadline = time.monotonic() + timeout_s
    with socket.create_connection((host, port), timeout=connect_timeout_s) as sock:
        (total,) = struct.unpack("Q", _recv_exact(sock, 8, deadline))
        if not 16 <= total <= _MAX_HANDSHAKE_BYTES:
            raise _NotDask(f"it announced a {total}-byte message")
        body = _recv_exact(sock, total, deadline)
    (n_frames,) = struct.unpack_from("Q", body)
    if not 1 <= n_frames <= 16 or 8 * (1 + n_frames) > total:
        raise _NotDask(f"it announced {n_frames} frames")
    lengths = struct.unpack_from(f"{n_frames}Q", body, 8)
    start = 8 * (1 + n_frames)
    if lengths[0] > total - start:
        raise _NotDask("its first frame is longer than its message")
    try:
        msg = msgpack.unpackb(body[start:start + lengths[0]], raw=False, strict_map_key=False)
    except Exception as e:                          # noqa: BLE001 - any decoding failure: not Dask
        raise _NotDask(f"its first frame is not msgpack ({type(e).__name__})") from None
    if not isinstance(msg, dict) or "compression" not in msg:
        raise _NotDask("its first message is not a Dask handshake")
    return msg


def check_scheduler(address: str, timeout_s: float = 3.0) -> str:
    """The scheduler ``address`` must parse (``tcp://host:port``, ``tls://…``, ``inproc://…``); for TCP a Dask
    server must send its handshake there (:func:`probe_dask_handshake`: connect within ``timeout_s``, the
    handshake within :data:`HANDSHAKE_TIMEOUT_S`), for TLS something must accept a connection, and an
    ``inproc://`` address must name a listener of this process; else a one-line :class:`SchedulerError` naming
    ``scheduler`` (checked before any work, in at most about 15 s)."""
    if not isinstance(address, str) or not address.strip():
        raise SchedulerError(f"scheduler: must be an address string such as tcp://host:8786, got {address!r}")
    try:
        proto, loc = parse_address(address)
    except (ValueError, TypeError) as e:
        raise SchedulerError(f"scheduler: {address!r} is not an address such as tcp://host:8786 "
                             f"({' '.join(str(e).split())})") from None
    if proto == "inproc":
        try:
            listener = _inproc.get_listener_for(loc)
        except (ValueError, TypeError):
            listener = None
        if listener is None:
            raise SchedulerError(f"scheduler: nothing listens at {address!r} in this process (an inproc:// "
                                 f"address names a scheduler started in the same Python process)")
        return address
    if proto not in ("tcp", "tls"):
        raise SchedulerError(f"scheduler: {address!r}: the protocol {proto}:// is not supported here (tcp:// or "
                             f"tls://)")
    host, _, port = loc.rpartition(":")
    if not port.isdigit() or not host or not 0 < int(port) < 65536:
        raise SchedulerError(f"scheduler: {address!r} is not an address such as tcp://host:8786 (no host:port)")
    host = host.strip("[]")
    if proto == "tls":
        try:
            with socket.create_connection((host, int(port)), timeout=timeout_s):
                pass
        except OSError as e:
            raise SchedulerError(f"scheduler: nothing answers at {address!r} "
                                 f"({e.strerror or type(e).__name__})") from None
        return address
    try:
        probe_dask_handshake(host, int(port), connect_timeout_s=timeout_s)
    except _Silent:
        raise SchedulerError(f"scheduler: {address!r} accepts connections but sent no Dask handshake within "
                             f"{HANDSHAKE_TIMEOUT_S:g} s (not a Dask scheduler)") from None
    except _NotDask as e:
        raise SchedulerError(f"scheduler: {address!r} is not a Dask scheduler: {e}") from None
    except _Closed:
        raise SchedulerError(f"scheduler: {address!r} closed the connection before any Dask handshake (not a "
                             f"Dask scheduler)") from None
    except OSError as e:
        raise SchedulerError(f"scheduler: nothing answers at {address!r} "
                             f"({e.strerror or type(e).__name__})") from None
    return address
