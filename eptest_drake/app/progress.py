"""The command line's progress: one updating bar with an ETA per running task on a terminal (tqdm), plain
periodic lines otherwise (a log file, CI), nothing with ``-q``.

:class:`Progress` is a sink in the sense of :mod:`eptest_drake.progress`: called with a line it prints the line
on stderr (above the bars); its :meth:`Progress.advance` moves the bar of a task (the fall's simulated time, the
sweep's finished cases, the report's steps).  Bars nest: a task started while another runs gets the next row.
Without a terminal a task prints one line each time it passes another tenth of its total, with the elapsed time
and the estimated time left, and a heartbeat line (elapsed time, done of total) whenever ``heartbeat_s`` (30 s)
went by without a line while it runs, so a log shows a long step is alive.
"""

import sys
import threading
import time

from tqdm import tqdm

__all__ = ["Progress"]

_PREFIX = "[eptest-drake] "
#: a terminal's bars are redrawn at least this often [s], so their elapsed time ticks while nothing advances
TICK_S = 0.5


class Progress:
    """Progress sink of the CLI.  ``quiet``: print nothing; ``stream``: where (default ``sys.stderr``);
    ``tty``: force bars on/off (default: whether ``stream`` is a terminal); ``heartbeat_s``: the longest silence
    of a running task in a log (module docstring)."""

    def __init__(self, quiet: bool = False, stream=None, tty=None, heartbeat_s: float = 30.0):
        self.quiet = bool(quiet)
        self.stream = stream
        self.tty = tty
        self.heartbeat_s = float(heartbeat_s)
        self._tasks = {}
        self._last_line = time.perf_counter()
        self._lock = threading.Lock()
        self._ticker = None
        self._stop = None

    def _tick(self) -> None:
        """Redraw every open bar each :data:`TICK_S` (a daemon thread, while a bar is open)."""
        while True:
            time.sleep(TICK_S)
            with self._lock:
                bars = [st["bar"] for st in self._tasks.values() if st["bar"] is not None]
                if not bars:
                    self._ticker = None
                    return
                for b in bars:
                    b.refresh()

    def _start_ticker(self) -> None:
        if self._ticker is None:
            self._ticker = threading.Thread(target=self._tick, name="eptest-progress-tick", daemon=True)
            self._ticker.start()

    def _heartbeat(self, stop: threading.Event) -> None:
        """While tasks run (log mode): a line for each of them after ``heartbeat_s`` without one."""
        while not stop.wait(min(1.0, self.heartbeat_s / 4)):
            with self._lock:
                if time.perf_counter() - self._last_line < self.heartbeat_s:
                    continue
                for task, st in list(self._tasks.items()):
                    el = time.perf_counter() - st["t0"]
                    print(f"{_PREFIX}{task}: still running, {st['done']:.4g}/{st['total']:.4g} {st['unit']} done, "
                          f"elapsed {el:.1f} s", file=self._out, flush=True)
                self._last_line = time.perf_counter()

    @property
    def _out(self):
        return self.stream if self.stream is not None else sys.stderr

    def _is_tty(self) -> bool:
        if self.tty is not None:
            return bool(self.tty)
        isatty = getattr(self._out, "isatty", None)
        return bool(isatty and isatty())

    def __call__(self, msg: str) -> None:
        if self.quiet and "warning:" not in msg:          # -q silences progress, not warnings
            return
        if self._tasks and self._is_tty():
            tqdm.write(_PREFIX + msg, file=self._out)
        else:
            with self._lock:
                print(_PREFIX + msg, file=self._out, flush=True)
                self._last_line = time.perf_counter()

    def advance(self, task: str, done: float, total: float, unit: str = "") -> None:
        """``done`` of ``total`` of ``task``; the task ends (its bar closes) when ``done`` reaches ``total``."""
        if self.quiet or total <= 0:
            return
        st = self._tasks.get(task)
        if st is None:
            st = {"t0": time.perf_counter(), "n0": done, "next": 0.1, "bar": None}
            while st["next"] * total <= done and st["next"] < 1.0 + 1e-9:
                st["next"] += 0.1          # what was done before the task was started here (a resumed sweep)
            if self._is_tty():
                st["bar"] = tqdm(total=total, initial=done, desc=task, unit=unit or "it", file=self._out,
                                 leave=not self._tasks,
                                 position=len(self._tasks), dynamic_ncols=True, mininterval=0.2,
                                 bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.4g}/{total:.4g} {unit} "
                                            "[{elapsed}<{remaining}]")
            with self._lock:
                self._tasks[task] = st
            if st["bar"] is not None:
                self._start_ticker()
            elif self._stop is None and self.heartbeat_s > 0:
                self._stop = threading.Event()
                threading.Thread(target=self._heartbeat, args=(self._stop,), daemon=True).start()
        st.update(done=done, total=total, unit=unit)
        bar = st["bar"]
        if bar is not None:
            with self._lock:
                bar.update(done - bar.n)
        elif done >= st["next"] * total or done >= total:
            el = time.perf_counter() - st["t0"]
            ran = done - st["n0"]
            eta = el * (total - done) / ran if ran > 0 else float("nan")
            with self._lock:
                print(f"{_PREFIX}{task}: {done:.4g}/{total:.4g} {unit} ({100 * done / total:.0f} %), elapsed "
                      f"{el:.1f} s, ETA {eta:.1f} s", file=self._out, flush=True)
                self._last_line = time.perf_counter()
            while st["next"] * total <= done and st["next"] < 1.0 + 1e-9:
                st["next"] += 0.1
        if done >= total:
            with self._lock:
                if bar is not None:
                    bar.close()
                del self._tasks[task]
            if not self._tasks:
                self._stop_heartbeat()

    def _stop_heartbeat(self) -> None:
        if self._stop is not None:
            self._stop.set()
            self._stop = None

    def close(self) -> None:
        """Close every bar still open (an interrupted or failed command)."""
        with self._lock:
            for st in self._tasks.values():
                if st["bar"] is not None:
                    st["bar"].close()
            self._tasks.clear()
        self._stop_heartbeat()
