"""A run's output folder is replaced as one unit, under real faults.

A full disk (a 200 kB tmpfs, mounted in a private mount namespace with
``unshare``), SIGKILL and SIGTERM at many instants, an older run's files,
leftovers of a killed writer, and a second run into the same folder at once.
"""

import json
import os
import shutil
import signal
import subprocess
import time

import numpy as np
import pytest

from recovery_drake.report.files import run_file_names
from recovery_drake.scenario import LoadScenario
from tests.cli_process import command, run

# What a paper run writes (Fig. 4 and 5; the paper has nothing for Fig. 6 to 8).
PAPER_FILES = run_file_names(LoadScenario(scenario_name="paper"))


def _set_of(folder):
    """(duration_s of summary.json, rows of trajectory.csv) of a whole set."""
    summary = json.loads((folder / "summary.json").read_text())
    rows = np.loadtxt(folder / "trajectory.csv", delimiter=",", skiprows=1).shape[0]
    return summary["duration_s"], rows


def _is_one_run(folder) -> bool:
    """Every file of the folder comes from one run: the summary's duration
    matches the trajectory's rows (100 a second, plus t = 0)."""
    duration, rows = _set_of(folder)
    return {p.name for p in folder.iterdir()} == set(PAPER_FILES) and rows == round(
        100 * duration
    ) + 1


def _leftovers(parent) -> list:
    return [p.name for p in parent.iterdir() if ".staging-" in p.name]


def test_a_full_disk_is_one_line_and_keeps_the_older_set(tmp_path):
    if shutil.which("unshare") is None:
        pytest.fail("util-linux's unshare is needed for this test")
    disk = tmp_path / "disk"
    disk.mkdir()
    out = disk / "out"
    script = (
        f"mount -t tmpfs -o size=500k tmpfs {disk} && "
        f"{' '.join(command('simulate', '--duration', '0.5', '--output', str(out)))} >/dev/null && "
        f"{' '.join(command('simulate', '--duration', '15', '--output', str(out)))}; "
        f"echo exit=$?; python3 -c \"import json; print(json.load(open('{out}/summary.json'))"
        f"['duration_s'])\"; ls -a {disk}"
    )
    completed = subprocess.run(
        ["unshare", "-rm", "sh", "-c", script], capture_output=True, text=True, timeout=300
    )
    lines = completed.stdout.split()
    assert "exit=2" in lines, completed.stdout + completed.stderr
    assert lines[lines.index("exit=2") + 1] == "0.5"  # the older set is intact
    assert not [name for name in lines if ".staging-" in name]
    error = [line for line in completed.stderr.splitlines() if line.startswith("recovery-drake")]
    assert error == [
        f"recovery-drake: error: {out}: cannot write: No space left on device; "
        "the folder is as it was"
    ], completed.stderr


def test_a_new_set_replaces_every_file_of_the_older_one(tmp_path):
    out = tmp_path / "out"
    code, _, _ = run(
        "simulate",
        "--duration",
        "0.3",
        "--output",
        str(out),
        "--animation",
        str(out / "animation.html"),
    )
    assert code == 0 and (out / "animation.html").is_file()
    code, _, _ = run("simulate", "--duration", "0.2", "--output", str(out))
    assert code == 0
    assert _is_one_run(out)  # no animation.html of the older run beside it
    assert _set_of(out)[0] == 0.2


def test_foreign_files_are_refused_before_the_run(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    code, stdout, stderr = run("simulate", "--duration", "15", "--output", str(out))
    assert code == 2 and stdout == "" and "notes.txt" in stderr
    assert (out / "notes.txt").read_text() == "mine"


def test_a_killed_writers_leftovers_are_removed(tmp_path):
    out = tmp_path / "out"
    stale = tmp_path / ".out.staging-k1lled_x"  # mkdtemp's 8 random characters
    stale.mkdir()
    (stale / "trajectory.csv").write_text("half")
    code, _, _ = run("simulate", "--duration", "0.2", "--output", str(out))
    assert code == 0 and not stale.exists() and _is_one_run(out)


def test_a_killed_page_writers_temporary_does_not_block_the_folder(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / ".anim.html.12345.tmp").write_text("<html>half")  # replaced_whole's, killed
    (out / ".notes.txt.12345.tmp").write_text("not ours")
    code, _, stderr = run(
        "simulate", "--duration", "0.2", "--output", str(out), "--animation", str(out / "a.html")
    )
    assert code == 2 and ".notes.txt.12345.tmp" in stderr and ".anim.html" not in stderr
    (out / ".notes.txt.12345.tmp").unlink()
    code, _, stderr = run(
        "simulate", "--duration", "0.2", "--output", str(out), "--animation", str(out / "a.html")
    )
    assert code == 0, stderr
    assert sorted(p.name for p in out.iterdir()) == sorted([*PAPER_FILES, "a.html"])


def test_a_second_run_into_the_same_folder_is_refused(tmp_path):
    out = tmp_path / "out"
    first = subprocess.Popen(  # 200 s simulated: several seconds of wall time
        command("simulate", "--duration", "200", "--output", str(out)),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        time.sleep(2.0)  # the first holds the folder from before its run
        code, _, stderr = run("simulate", "--duration", "0.2", "--output", str(out))
        assert code == 2 and "another run is writing into this folder" in stderr
    finally:
        first_stdout, first_stderr = first.communicate(timeout=120)
    assert first.returncode == 0, first_stderr
    assert first.returncode == 0 and _set_of(out)[0] == 200.0


@pytest.mark.parametrize("signal_number", [signal.SIGKILL, signal.SIGTERM])
def test_a_kill_at_any_instant_leaves_one_whole_set(tmp_path, signal_number):
    """Killed at 8 instants of a run that replaces an older one: old or new, whole."""
    out = tmp_path / "out"
    assert run("simulate", "--duration", "0.3", "--output", str(out))[0] == 0
    environment = {k: v for k, v in os.environ.items() if k != "PYTHONWARNINGS"}
    outcomes = set()
    for delay in np.linspace(1.0, 3.2, 8):
        process = subprocess.Popen(
            command("simulate", "--duration", "1.5", "--output", str(out)),
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            env=environment,
        )
        time.sleep(delay)
        process.send_signal(signal_number)
        _, stderr = process.communicate(timeout=60)
        assert _is_one_run(out), (delay, sorted(p.name for p in out.iterdir()))
        outcomes.add(_set_of(out)[0])
        if signal_number == signal.SIGTERM and process.returncode != 0:
            # 130 once our code runs; -15 for a signal within Python's start-up.
            assert process.returncode in (130, -signal.SIGTERM), process.returncode
            assert b"Traceback" not in stderr, stderr
            assert not _leftovers(tmp_path)  # cleaned up on the way out
    assert outcomes <= {0.3, 1.5}


# ---- found by the hostile review of issue 8 --------------------------------------


def _simulate_in_process(capsys, *args):
    from recovery_drake.cli import main

    code = main(["simulate", "--duration", "0.2", *args])
    stdout, stderr = capsys.readouterr()
    return code, stdout, stderr


def test_a_symbolic_link_to_a_folder_gets_the_results_in_its_target(tmp_path, capsys):
    target = tmp_path / "target"
    target.mkdir()
    link = tmp_path / "link"
    link.symlink_to(target)
    for _ in range(2):  # the second run replaces the first's set, through the link
        code, _, stderr = _simulate_in_process(capsys, "--output", str(link))
        assert code == 0, stderr
    assert link.is_symlink() and os.readlink(link) == str(target)
    assert _is_one_run(target)
    assert not [p.name for p in tmp_path.iterdir() if p.name.startswith(".link.staging")]
    assert not _leftovers(tmp_path)


def test_a_dangling_symbolic_link_is_refused_before_the_run(tmp_path, capsys):
    link = tmp_path / "link"
    link.symlink_to(tmp_path / "nowhere")
    code, stdout, stderr = _simulate_in_process(capsys, "--output", str(link))
    assert (code, stdout) == (2, "")
    assert stderr.startswith("recovery-drake: error: ") and "does not exist" in stderr
    code, _, stderr = run("analyze", "--output", str(link))
    assert code == 2 and "does not exist" in stderr and stderr.count("\n") == 1


def test_a_folder_named_with_glob_characters_leaves_other_folders_alone(tmp_path, capsys):
    other = tmp_path / ".other.staging-abc"
    other.mkdir()
    (other / "trajectory.csv").write_text("another run's, in progress")
    code, _, stderr = _simulate_in_process(capsys, "--output", str(tmp_path / "o*"))
    assert code == 0, stderr
    assert (other / "trajectory.csv").is_file()
    assert _is_one_run(tmp_path / "o*")


def test_an_animation_in_a_subfolder_of_the_output_is_refused_before_the_run(tmp_path, capsys):
    out = tmp_path / "res"
    code, _, _ = _simulate_in_process(capsys, "--output", str(out))
    assert code == 0
    code, stdout, stderr = _simulate_in_process(
        capsys, "--output", str(out), "--animation", str(out / "anim" / "a.html")
    )
    assert (code, stdout) == (2, "") and "in a subfolder of the output folder" in stderr
    assert _is_one_run(out) and not (out / "anim").exists()


def test_a_read_only_folder_keeps_its_permissions(tmp_path, capsys):
    out = tmp_path / "out"
    code, _, _ = _simulate_in_process(capsys, "--output", str(out))
    out.chmod(0o555)
    try:
        code, _, stderr = _simulate_in_process(capsys, "--output", str(out))
        assert code == 0, stderr
        assert out.stat().st_mode & 0o777 == 0o555
        assert not _leftovers(tmp_path)
    finally:
        out.chmod(0o755)


def test_analyze_checks_its_folder_before_the_analysis(tmp_path, capsys, monkeypatch):
    import recovery_drake.analysis.analyze
    from recovery_drake.cli import main

    def must_not_run(*args, **kwargs):
        raise AssertionError("the analysis ran before the folder was checked")

    monkeypatch.setattr(recovery_drake.analysis.analyze, "analyze", must_not_run)
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    assert main(["analyze", "--output", str(out)]) == 2
    assert "notes.txt" in capsys.readouterr().err
    (out / "notes.txt").unlink()
    out.rmdir()
    out.write_text("a file")
    assert main(["analyze", "--output", str(out)]) == 2
    assert "it is not a folder" in capsys.readouterr().err


def test_a_folder_whose_name_extends_another_keeps_its_lock_and_staging(tmp_path, capsys):
    """A run into x removed .x.staging-foo.lock, the lock of the folder x.staging-foo."""
    sibling_lock = tmp_path / ".x.staging-foo.lock"
    sibling_lock.write_text("")
    sibling_staging = tmp_path / ".x.staging-foo.staging-abcdefgh"
    sibling_staging.mkdir()
    code, _, stderr = _simulate_in_process(capsys, "--output", str(tmp_path / "x"))
    assert code == 0, stderr
    assert sibling_lock.exists() and sibling_staging.is_dir()


def test_an_animation_symbolic_link_is_followed(tmp_path, capsys):
    pages = tmp_path / "pages"
    pages.mkdir()
    (pages / "real.html").write_text("old")
    link = tmp_path / "link.html"
    link.symlink_to(pages / "real.html")
    code, _, stderr = _simulate_in_process(
        capsys, "--output", str(tmp_path / "out"), "--animation", str(link)
    )
    assert code == 0, stderr
    assert link.is_symlink() and "<html" in (pages / "real.html").read_text().lower()
    dangling = tmp_path / "dangling.html"
    dangling.symlink_to(tmp_path / "nowhere" / "a.html")
    code, _, stderr = _simulate_in_process(
        capsys, "--output", str(tmp_path / "out"), "--animation", str(dangling)
    )
    assert code == 2 and "does not exist" in stderr and dangling.is_symlink()
