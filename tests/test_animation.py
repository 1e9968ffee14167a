"""The animation a user sees: --animation, --meshcat, and the page in a browser.

The browser test opens the recorded page in headless Chromium (Debian's
``chromium``, which ``.ci/run`` and ``make test`` install where missing),
takes a screenshot into the test's temporary folder, and checks that the
scene's objects are drawn: against the same page with an empty scene, and by
the colours of the arm's links; and that the drawn scene spans most of the
view, not a corner of it.  It skips only outside CI when Chromium is truly
missing.
"""

import base64
import os
import re
import urllib.request
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from recovery_drake.visualization.meshcat import MakeMeshcat, PrepareMeshcatScene
from tests.cli_process import interrupt, read_until, reap, run, start_meshcat_run
from tools.screenshot import find_chromium, screenshot_html

SCREEN = (1280, 800)


@pytest.fixture(scope="module")
def animation(tmp_path_factory):
    """A 2 s paper run recorded by the command line: (page, output folder)."""
    folder = tmp_path_factory.mktemp("animation")
    page = folder / "pages" / "paper.html"
    code, stdout, stderr = run(
        "simulate", "--duration", "2", "--output", str(folder / "out"), "--animation", str(page)
    )
    assert code == 0, stderr
    assert f"animation written to {page}" in stdout
    # Meshcat's own "listening" log line is kept off stderr.
    assert stderr.strip() == ""
    return page, folder / "out"


def test_animation_is_a_self_contained_page(animation):
    page, out = animation
    html = page.read_text()
    assert html.lstrip().lower().startswith("<!doctype html") or "<html" in html[:200].lower()
    assert page.stat().st_size > 1_000_000  # meshcat's JavaScript is inline
    # The recording is one of the commands the page replays offline.
    commands = [
        base64.b64decode(payload)
        for payload in re.findall(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)", html)
    ]
    (recording,) = [command for command in commands if b"set_animation" in command]
    assert b"/drake/visualizer/quadrotor_body" in recording
    assert not re.search(r"<script[^>]+src=", html)
    assert (out / "trajectory.csv").is_file()
    assert not any(p.name.startswith(".") for p in page.parent.iterdir())


@pytest.mark.parametrize(
    "name, expected",
    [("movie.txt", "must be a .html file name"), ("movie", "must be a .html file name")],
)
def test_animation_needs_an_html_name(tmp_path, name, expected):
    code, stdout, stderr = run("simulate", "--animation", str(tmp_path / name))
    assert code == 2 and "Traceback" not in stderr
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("recovery-drake: error:")
    assert expected in lines[0]


def test_unwritable_animation_path_fails_before_the_run(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    out = tmp_path / "out"
    code, stdout, stderr = run(
        "simulate", "--output", str(out), "--animation", str(blocker / "sub" / "a.html")
    )
    assert code == 2 and "Traceback" not in stderr
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("recovery-drake: error:")
    assert "cannot write the animation" in lines[0] and str(blocker) in lines[0]
    assert not out.exists()  # nothing was simulated or written


def test_animation_path_that_is_a_folder(tmp_path):
    folder = tmp_path / "taken.html"
    folder.mkdir()
    code, _, stderr = run("simulate", "--output", str(tmp_path / "o"), "--animation", str(folder))
    assert code == 2 and len(stderr.strip().splitlines()) == 1
    assert "it is a folder" in stderr


def test_meshcat_serves_on_localhost_until_interrupted(tmp_path):
    """--meshcat prints a localhost address, serves the scene, stops on Ctrl+C."""
    out = tmp_path / "out"
    process = start_meshcat_run(out)
    try:
        first = process.stdout.readline()
        assert first.startswith("meshcat: http://localhost:"), first
        url = first.split()[1]
        lines = read_until(process, "press Ctrl+C", [first])
        with urllib.request.urlopen(url, timeout=10) as response:
            page = response.read().decode()
        assert response.status == 200 and "meshcat" in page.lower()
        assert any("results written to" in line for line in lines)
        assert process.poll() is None  # still serving
    except BaseException:
        reap(process)
        raise
    code, stdout, stderr = interrupt(process, timeout=20)
    assert code == 130, stderr
    assert "meshcat: stopped" in stdout and "Traceback" not in stderr
    assert (out / "summary.json").is_file()


# ---- the page in a browser ------------------------------------------------------


@pytest.fixture(scope="module")
def chromium():
    path = find_chromium()
    if path is None:
        if os.environ.get("CI"):
            pytest.fail("chromium is missing in CI: .ci/run must install it")
        pytest.fail("chromium is not installed: make test installs it (apt-get install chromium)")
    return path


def _pixels(path):
    from PIL import Image

    with Image.open(path) as image:
        assert image.size == SCREEN
        return np.asarray(image.convert("RGB")).astype(int)


def _hue_counts(rgb):
    """Pixels of clearly coloured (saturated, not dark) hues, by colour name."""
    from PIL import Image

    hsv = np.asarray(Image.fromarray(rgb.astype(np.uint8)).convert("HSV")).astype(int)
    hue, saturation, value = hsv[..., 0] * 360 / 255, hsv[..., 1], hsv[..., 2]
    coloured = (saturation > 120) & (value > 60)
    bands = {"orange": (15, 45), "green": (90, 160), "blue": (200, 240), "magenta": (280, 330)}
    return {
        name: int(np.sum(coloured & (hue >= lo) & (hue < hi))) for name, (lo, hi) in bands.items()
    }


def _illustration_geometry_count(scenario):
    from pydrake.geometry import Role

    from recovery_drake.systems.diagrams import QUERY_OBJECT_OUTPUT, MakeRecoveryDiagram

    diagram = MakeRecoveryDiagram(scenario, scene_graph=True)
    query = diagram.GetOutputPort(QUERY_OBJECT_OUTPUT).Eval(diagram.CreateDefaultContext())
    return len(query.inspector().GetAllGeometryIds(Role.kIllustration))


def test_browser_draws_the_scene(chromium, animation, paper_scenario, tmp_path):
    page, _ = animation
    empty = MakeMeshcat()
    PrepareMeshcatScene(empty, paper_scenario)
    empty_page = tmp_path / "empty.html"
    empty_page.write_text(empty.StaticHtml())
    shots = {"scene": tmp_path / "scene.png", "empty": tmp_path / "empty.png"}
    # The scene page is shot once every registered shape is a mesh in the
    # page and its recording is paused at t = 1 s; the empty page at once.
    meshes = _illustration_geometry_count(paper_scenario)
    assert meshes == 16
    with ThreadPoolExecutor(max_workers=2) as pool:
        jobs = [
            pool.submit(
                screenshot_html,
                page,
                shots["scene"],
                window_size=SCREEN,
                min_meshes=meshes,
                animation_time_s=1.0,
            ),
            pool.submit(
                screenshot_html, empty_page, shots["empty"], window_size=SCREEN, min_meshes=0
            ),
        ]
        for job in jobs:
            job.result()
    scene, blank = _pixels(shots["scene"]), _pixels(shots["empty"])

    distinct = len(np.unique(scene.reshape(-1, 3), axis=0))
    drawn = np.abs(scene - blank).max(axis=2) > 30
    changed = np.mean(drawn)
    rows, columns = np.nonzero(drawn)
    width = (columns.max() - columns.min() + 1) / SCREEN[0]
    height = (rows.max() - rows.min() + 1) / SCREEN[1]
    dark = np.mean(scene.max(axis=2) < 60) - np.mean(blank.max(axis=2) < 60)
    hues, blank_hues = _hue_counts(scene), _hue_counts(blank)
    print(
        f"distinct colours {distinct}, changed {changed:.4f}, drawn box {width:.2f} x "
        f"{height:.2f}, dark {dark:.4f}, hues {hues}"
    )
    # Not blank: many colours, and the scene covers a good part of the view
    # that the empty page (same camera and background) leaves bare.
    assert distinct > 1000
    assert changed > 0.01
    # Framed to fill the view: what is drawn spans most of its width and
    # height (at t = 1 s the quadrotor is half-way up to the arm).
    assert width > 0.6 and height > 0.6
    # The carrier's underside is the large dark shape.
    assert dark > 0.01
    # The arm's links (blue, orange, green) and the rally point (magenta) are drawn;
    # the empty page has none of these colours.
    for name in ("orange", "green", "blue"):
        assert hues[name] > 100, name
        assert blank_hues[name] == 0, name
    assert hues["magenta"] > 20


def test_help_explains_the_viewer_options():
    code, stdout, _ = run("simulate", "--help")
    assert code == 0
    for option in ("--meshcat", "--animation FILE.html", "localhost", "offline"):
        assert option in " ".join(stdout.split())
