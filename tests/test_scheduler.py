"""A foreign ``--scheduler`` is refused in one line within 30 s (a silent listener, junk bytes, an HTTP server,
an ``inproc://`` address of no listener), never a hang or a traceback; the local cluster listens on 127.0.0.1
only and keeps its scratch space inside the store (so inside ``--out``), removed when it closes.

Every fake server listens on 127.0.0.1 only, serves a bounded number of connections and stops by itself."""

import contextlib
import http.server
import os
import socket
import threading
import time
from pathlib import Path

import psutil
import pytest

from eptest_drake.analysis import sweeps
from eptest_drake.analysis.sweeps.engine import Cluster, _scratch_dir
from eptest_drake.app.cli import main

#: connections a fake server serves before it stops (the CLI makes one probe; a bounded margin)
MAX_CONNECTIONS = 8
#: how long a fake server lives at most [s]
LIFETIME_S = 60.0


class _FakeServer:
    """A TCP server on 127.0.0.1 (an ephemeral port) that answers each connection with ``behaviour`` ("silent":
    accept and say nothing until the client leaves; "junk": send bytes that announce an absurd message), at
    most :data:`MAX_CONNECTIONS` connections and :data:`LIFETIME_S` seconds."""

    def __init__(self, behaviour: str):
        self.behaviour = behaviour
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(4)
        self.sock.settimeout(0.5)
        self.port = self.sock.getsockname()[1]
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._serve, daemon=True)
        self.thread.start()

    def _serve(self):
        t_end = time.monotonic() + LIFETIME_S
        served = 0
        conns = []
        while not self.stop.is_set() and served < MAX_CONNECTIONS and time.monotonic() < t_end:
            try:
                c, _ = self.sock.accept()
            except OSError:
                continue
            served += 1
            conns.append(c)
            if self.behaviour == "junk":
                try:
                    c.sendall(b"\xff" * 7 + b"\x7f" + os.urandom(64))
                except OSError:
                    pass
        for c in conns:
            c.close()
        self.sock.close()

    def close(self):
        self.stop.set()
        self.thread.join(timeout=5)


class _Http400(http.server.BaseHTTPRequestHandler):
    def do_GET(self):                       # noqa: N802 - the handler API
        self.send_error(400)

    def log_message(self, *a):
        pass


@pytest.fixture
def fake_scheduler(request):
    """(address, stop) of a fake server of the kind ``request.param``: silent, junk or http (answers 400)."""
    kind = request.param
    if kind == "http":
        srv = http.server.HTTPServer(("127.0.0.1", 0), _Http400)
        srv.timeout = 0.5
        t_end = time.monotonic() + LIFETIME_S

        def serve():
            n = 0
            while n < MAX_CONNECTIONS and time.monotonic() < t_end and not getattr(srv, "_stop", False):
                srv.handle_request()
                n += 1
            srv.server_close()

        th = threading.Thread(target=serve, daemon=True)
        th.start()
        yield f"tcp://127.0.0.1:{srv.server_address[1]}"
        srv._stop = True
        th.join(timeout=5)
    else:
        srv = _FakeServer(kind)
        yield f"tcp://127.0.0.1:{srv.port}"
        srv.close()


@pytest.mark.parametrize("fake_scheduler", ["silent", "junk", "http"], indirect=True)
def test_a_foreign_scheduler_is_refused_in_one_line_within_30_s(fake_scheduler, tmp_path, capsys):
    """``sweep --scheduler tcp://127.0.0.1:PORT`` at a server that is not Dask: exit 2, one ``error:
    --scheduler: …`` line, within 30 s (the silent one: the 10 s handshake limit), nothing written in --out."""
    t0 = time.monotonic()
    rc = main(["sweep", "--scheduler", fake_scheduler, "--out", str(tmp_path / "out"), "-q"])
    wall = time.monotonic() - t0
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and err[0].startswith("error: --scheduler: "), err
    assert wall < 30.0, wall
    assert not (tmp_path / "out").exists()
    print(f"refused in {wall:.2f} s: {err[0]}")


def test_an_inproc_address_of_no_listener_is_refused_at_once():
    t0 = time.monotonic()
    with pytest.raises(sweeps.SchedulerError, match="^scheduler: nothing listens at 'inproc://nowhere' in this process"):
        sweeps.check_scheduler("inproc://nowhere")
    assert time.monotonic() - t0 < 1.0


def _listening(pids):
    out = []
    for c in psutil.net_connections(kind="inet"):
        if c.status == psutil.CONN_LISTEN and c.pid in pids:
            out.append(c.laddr.ip)
    return out


def test_the_local_cluster_listens_on_loopback_only_and_scratches_inside_the_store(tmp_path):
    """Every listening socket of the driver and its worker processes (scheduler, nanny, worker, dashboard) is
    on 127.0.0.1; Dask's scratch space is ``<store>/.dask-scratch-<pid>`` and is gone after the close; a killed
    run's scratch directory is removed by the next one."""
    store = tmp_path / "store"
    store.mkdir()
    (store / ".dask-scratch-999999999").mkdir()            # a killed run's (no such process)
    scratch = _scratch_dir(store)
    assert scratch == store / f".dask-scratch-{os.getpid()}" and not (store / ".dask-scratch-999999999").exists()
    with Cluster(1, None, scratch) as c:
        me = psutil.Process()
        pids = {me.pid} | {p.pid for p in me.children(recursive=True)}
        ips = _listening(pids)
        assert ips and set(ips) == {"127.0.0.1"}, ips
        assert c.client.dashboard_link.startswith("http://127.0.0.1:")
        assert any(p.name == "dask-scratch-space" for p in scratch.iterdir())
    assert not scratch.exists()


KILLED_SWEEP = """
sweep:
  duration_s: 1.0
  rate_error_deg_s: [0.0, 0.5, 1.0, 2.0, 3.0, 4.0]
  rate_error_direction_deg: [0.0]
  cm_offset_m: [1.0e-4]
  cm_offset_directions: [[0.0, 1.0, 0.0]]
  inertia_scale_Cx: [1.0]
  mc_cases: 0
"""


@pytest.mark.slow
def test_a_killed_sweep_driver_leaves_no_warning_and_no_scratch(tmp_path):
    """SIGKILL to the driver alone once a case is stored (its workers and multiprocessing's resource tracker
    outlive it): no "leaked semaphore" warning or traceback once every process it started is gone; the next run
    on the store removes the killed run's scratch directory and resumes."""
    import signal
    import subprocess
    import sys

    (tmp_path / "c.yaml").write_text(KILLED_SWEEP)
    out = tmp_path / "out"
    store = out / "sweep_store"
    cli = [sys.executable, "-m", "eptest_drake.app.cli", "--config", str(tmp_path / "c.yaml"), "--out", str(out),
           "sweep", "--workers", "1", "-q"]
    p = subprocess.Popen(cli, start_new_session=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        t0 = time.time()
        while time.time() - t0 < 600 and not list(store.glob("*.json")) and p.poll() is None:
            time.sleep(0.05)
        assert p.poll() is None, p.communicate()[1][-2000:]
        os.kill(p.pid, signal.SIGKILL)                         # the driver only
        try:
            _, err = p.communicate(timeout=240)                # EOF once every process holding stderr is gone
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            _, err = p.communicate(timeout=60)
    finally:
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(p.pid, signal.SIGKILL)
    assert "leaked" not in err and "Traceback" not in err, err[-3000:]
    assert list(store.glob(".dask-scratch-*"))                  # the killed run's, until the next run
    r = subprocess.run(cli, capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-2000:]
    assert not list(store.glob(".dask-scratch-*"))
