"""A sweep's progress where its user looks: a terminal, a log, a notebook.

- On a terminal: a tqdm bar on stderr (runs done of the total, runs per
  second, time left, how many were recovered).
- In Jupyter: tqdm's notebook bar (``tqdm.auto``) where ipywidgets is
  installed, else the lines below (Jupyter shows stderr under the cell).
- Anywhere else (a pipe, a file, a batch job's log): one line on stderr at
  most every LINE_PERIOD_S, and one at the end: ``label: done/total runs,
  rate runs/s, time left, successes recovered``.
"""

import sys
import time

# How often a line is written where no bar can be drawn (s).
LINE_PERIOD_S = 5.0


def _in_jupyter() -> bool:
    """Whether this runs in a Jupyter kernel (an IPython ZMQ shell)."""
    shell = sys.modules.get("IPython")
    if shell is None:
        return False
    try:
        ipython = shell.get_ipython()
    except AttributeError:
        return False
    return ipython is not None and type(ipython).__name__ == "ZMQInteractiveShell"


def _has_widgets() -> bool:
    try:
        import ipywidgets  # noqa: F401
    except ImportError:
        return False
    return True


def _duration(seconds: float) -> str:
    seconds = max(0, round(seconds))
    minutes, seconds = divmod(seconds, 60)
    hours, minutes = divmod(minutes, 60)
    if hours:
        return f"{hours} h {minutes:02d} min"
    if minutes:
        return f"{minutes} min {seconds:02d} s"
    return f"{seconds} s"


class SweepProgress:
    """``progress(done, total, successes)`` as rows land; ``close()`` at the end.

    Args:
        total: the sweep's runs; initial: those done before (a resume).
        label: the line's and the bar's name.
        stream: where the lines go (stderr by default).
    """

    def __init__(self, total: int, initial: int, label: str, stream=None):
        self._stream = sys.stderr if stream is None else stream
        self._total, self._initial, self._label = total, initial, label
        self._start = time.monotonic()
        self._last_line = None
        self._state = (initial, 0)
        self._bar = None
        terminal = getattr(self._stream, "isatty", lambda: False)()
        if terminal or (_in_jupyter() and _has_widgets()):
            if terminal:
                from tqdm import tqdm
            else:
                from tqdm.notebook import tqdm
            self._bar = tqdm(
                total=total,
                initial=initial,
                unit="run",
                desc=label,
                smoothing=0.1,
                file=self._stream,
                dynamic_ncols=True,
            )

    def __call__(self, done: int, total: int, successes: int) -> None:
        self._state = (done, successes)
        if self._bar is not None:
            # update(), not n =: tqdm's runs per second and time left follow it.
            self._bar.set_postfix_str(f"{successes} recovered", refresh=False)
            self._bar.update(done - self._bar.n)
            return
        now = time.monotonic()
        if self._last_line is None or now - self._last_line >= LINE_PERIOD_S:
            self._write_line(now)

    def _write_line(self, now: float) -> None:
        self._last_line = now
        done, successes = self._state
        ran = done - self._initial
        elapsed = now - self._start
        rate = ran / elapsed if elapsed > 0 and ran > 0 else None
        left = (
            _duration((self._total - done) / rate)
            if rate
            else ("none" if done >= self._total else "unknown")
        )
        shown = f"{rate:.2f} runs/s" if rate else "- runs/s"
        print(
            f"{self._label}: {done}/{self._total} runs, {shown}, {left} left, "
            f"{successes} recovered",
            file=self._stream,
            flush=True,
        )

    def close(self) -> None:
        """Closes the bar, or writes the last line (where the sweep ended)."""
        if self._bar is not None:
            self._bar.close()
        else:
            self._write_line(time.monotonic())
