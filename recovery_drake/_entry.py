"""The command line's first lines: from here on a stop signal is one line.

Python turns SIGINT into KeyboardInterrupt from its start-up; SIGTERM and
SIGHUP end a process at once by default.  From this module's first line the
three raise KeyboardInterrupt, and the import of the command line (and with
it, later, Drake's) runs inside the handler that reports one: ``recovery-drake:
interrupted``, exit 130, never a traceback.  ``cli.run_command`` takes over
from there (it cleans up what a command was writing).  The console script
``recovery-drake`` and ``python -m recovery_drake`` both start here; a signal
within the interpreter's own start-up, before this line, is Python's to report.
"""

# The interpreter's own signal module (built in, loaded at start-up: importing
# it takes no time), not ``signal``, whose import of enum a signal could cut.
import _signal
import os


def _stop(number, frame):
    raise KeyboardInterrupt


for _number in (_signal.SIGINT, _signal.SIGTERM, _signal.SIGHUP):
    _signal.signal(_number, _stop)

try:
    import signal
    import sys
except KeyboardInterrupt:  # within these two imports: nothing to clean up
    os.write(2, b"recovery-drake: interrupted\n")
    os._exit(130)

# What cli.EXIT_INTERRUPTED says (cli is not imported yet when this is needed).
_EXIT_INTERRUPTED = 130


def main() -> int:
    """Imports the command line and runs it (cli.run_command)."""
    try:
        from recovery_drake.cli import run_command
    except KeyboardInterrupt:
        for number in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
            signal.signal(number, signal.SIG_IGN)
        try:
            sys.stderr.write("recovery-drake: interrupted\n")
            sys.stderr.flush()
        except (OSError, ValueError, AttributeError):
            pass
        return _EXIT_INTERRUPTED
    return run_command()
