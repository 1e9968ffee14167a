"""Running the recovery-drake command line in a subprocess, for the CLI tests."""

import os
import shutil
import signal
import subprocess
import sys


def command(*args) -> list:
    """The installed console script with args (python -m recovery_drake where absent)."""
    script = shutil.which("recovery-drake")
    return [script, *args] if script else [sys.executable, "-m", "recovery_drake", *args]


def run(*args, timeout: float = 300):
    """Runs the command; returns (exit code, stdout, stderr)."""
    completed = subprocess.run(command(*args), capture_output=True, text=True, timeout=timeout)
    return completed.returncode, completed.stdout, completed.stderr


def start_meshcat_run(output, duration_s: float = 0.3) -> subprocess.Popen:
    """A --meshcat run; stdout unbuffered, so each line arrives as printed."""
    return subprocess.Popen(
        command("simulate", "--meshcat", "--duration", str(duration_s), "--output", str(output)),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )


def read_until(process: subprocess.Popen, text: str, lines: list) -> list:
    """Appends stdout lines to ``lines`` until one contains ``text``; returns lines."""
    while not lines or text not in lines[-1]:
        line = process.stdout.readline()
        assert line, "".join(lines) + process.stderr.read()
        lines.append(line)
    return lines


def interrupt(process: subprocess.Popen, timeout: float = 60):
    """Sends SIGINT, waits; returns (exit code, stdout, stderr). Kills it on failure."""
    try:
        process.send_signal(signal.SIGINT)
        stdout, stderr = process.communicate(timeout=timeout)
    finally:
        reap(process)
    return process.returncode, stdout, stderr


def reap(process: subprocess.Popen) -> None:
    """Kills the process if it still runs, and closes its pipes."""
    if process.poll() is None:
        process.kill()
    process.wait()
    for stream in (process.stdin, process.stdout, process.stderr):
        if stream is not None:
            stream.close()
