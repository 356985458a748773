"""The command line's progress: one updating bar with an ETA per running task on a terminal (tqdm), plain
periodic lines otherwise (a log file, CI), nothing with ``-q``.

:class:`Progress` is a sink in the sense of :mod:`eptest_drake.progress`: called with a line it prints the line
on stderr (above the bars); its :meth:`Progress.advance` moves the bar of a task (the fall's simulated time, the
sweep's finished cases, the report's steps).  Bars nest: a task started while another runs gets the next row.
Without a terminal a task prints one line each time it advances by another tenth of its total, with the elapsed
time and the estimated time left: a tqdm bar too, throttled by its own ``miniters`` (a tenth of the total,
``mininterval`` 0) and drawn as plain lines (:class:`_Lines`); and a heartbeat line (elapsed time, done of
total) whenever ``heartbeat_s`` (30 s) went by without a line while it runs, so a log shows a long step is alive.
"""

import sys
import threading
import time

from tqdm import tqdm

__all__ = ["Progress"]

_PREFIX = "[eptest-drake] "
#: a terminal's bars are redrawn at least this often [s], so their elapsed time ticks while nothing advances
TICK_S = 0.5


class _Lines:
    """A file for tqdm that turns its in-place redraws (carriage returns, cursor moves, padding) into one
    printed line per redraw on ``out``."""

    def __init__(self, out, on_line=None):
        self.out = out
        self.on_line = on_line

    def write(self, s: str) -> None:
        for part in s.replace("\x1b[A", "\n").replace("\r", "\n").split("\n"):
            if part.strip():
                print(part.rstrip(), file=self.out, flush=True)
                if self.on_line is not None:
                    self.on_line()

    def flush(self) -> None:
        pass


#: the plain line of a task: what it has done of its total, the elapsed time and the estimated time left
_PLAIN = "{desc}: {n:.4g}/{total:.4g} {unit} ({percentage:.0f} %), elapsed {elapsed_s:.1f} s, ETA {remaining_s:.1f} s"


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
        self._lock = threading.Lock()
        self._ticker = None
        self._stop = None
        self._last_line = time.perf_counter()

    def _lined(self) -> None:
        self._last_line = time.perf_counter()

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

    def _stop_heartbeat(self) -> None:
        if self._stop is not None:
            self._stop.set()
            self._stop = None

    def _tick(self) -> None:
        """Redraw every open bar each :data:`TICK_S` (a daemon thread, while a bar is open)."""
        while True:
            time.sleep(TICK_S)
            with self._lock:
                bars = [st["bar"] for st in self._tasks.values() if st["tty"]]
                if not bars:
                    self._ticker = None
                    return
                for b in bars:
                    b.refresh()

    def _start_ticker(self) -> None:
        if self._ticker is None:
            self._ticker = threading.Thread(target=self._tick, name="eptest-progress-tick", daemon=True)
            self._ticker.start()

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
            print(_PREFIX + msg, file=self._out, flush=True)
            self._last_line = time.perf_counter()

    def advance(self, task: str, done: float, total: float, unit: str = "") -> None:
        """``done`` of ``total`` of ``task``; the task ends (its bar closes) when ``done`` reaches ``total``."""
        if self.quiet or total <= 0:
            return
        st = self._tasks.get(task)
        if st is None:
            st = {"bar": None, "tty": self._is_tty(), "t0": time.perf_counter()}
            if st["tty"]:
                st["bar"] = tqdm(total=total, initial=done, desc=task, unit=unit or "it", file=self._out,
                                 leave=not self._tasks,
                                 position=len(self._tasks), dynamic_ncols=True, mininterval=0.2,
                                 bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.4g}/{total:.4g} {unit} "
                                            "[{elapsed}<{remaining}]")
            else:   # plain lines: tqdm's own throttling, a line per tenth of the total; none at the start
                st["bar"] = tqdm(total=total, initial=done, desc=_PREFIX + task, unit=unit, file=_Lines(self._out, self._lined),
                                 leave=False, miniters=total / 10, mininterval=0, delay=1e-9, smoothing=0,
                                 bar_format=_PLAIN)
                # lines at the tenths of the total: count what was done before the task started (a resumed
                # sweep) as printed up to the tenth below it
                st["bar"].last_print_n = total / 10 * int(done / (total / 10) + 1e-9)
            with self._lock:
                self._tasks[task] = st
            if st["tty"]:
                self._start_ticker()
            elif self._stop is None and self.heartbeat_s > 0:
                self._stop = threading.Event()
                threading.Thread(target=self._heartbeat, args=(self._stop,), daemon=True).start()
        st.update(done=done, total=total, unit=unit)
        bar = st["bar"]
        with self._lock:
            bar.update(done - bar.n)
        if done >= total:
            with self._lock:
                if not st["tty"] and bar.last_print_n < bar.n:
                    bar.refresh()               # the last line: the task done
                bar.close()
                del self._tasks[task]
            if not self._tasks:
                self._stop_heartbeat()

    def close(self) -> None:
        """Close every bar still open (an interrupted or failed command)."""
        with self._lock:
            for st in self._tasks.values():
                st["bar"].close()
            self._tasks.clear()
        self._stop_heartbeat()
