"""``recovery-drake analyze``: the files it writes, their content, and bad input."""

import json
import math
import shutil
import subprocess
import sys

import numpy as np
import pytest
from pydrake.systems.controllers import LinearQuadraticRegulator

from recovery_drake.cli import main
from recovery_drake.scenario import LoadScenario, paper_scenario_path, scenario_to_yaml

FIGURES = ("closed_loop_eigenvalues.png", "loop_margins.png", "gain_sweep.png")
LOOPS = ("altitude", "x", "y", "roll", "pitch", "yaw", "joint1", "joint2", "joint3")
GAIN_SETS = ("K_z", "K_xy", "K_tau_roll", "K_tau_pitch", "K_tau_yaw", "K_arm")


def _run(*args):
    command = shutil.which("recovery-drake") or sys.executable
    prefix = [] if command.endswith("recovery-drake") else ["-m", "recovery_drake"]
    completed = subprocess.run([command, *prefix, *args], capture_output=True, text=True)
    return completed.returncode, completed.stdout, completed.stderr


@pytest.fixture(scope="module")
def analyzed(tmp_path_factory):
    out = tmp_path_factory.mktemp("analysis")
    code, stdout, stderr = _run("analyze", "--scenario", "paper", "--output", str(out))
    assert code == 0, stderr
    return out, stdout, json.loads((out / "linearization.json").read_text())


def test_writes_json_and_figures(analyzed):
    out, stdout, _ = analyzed
    names = {p.name for p in out.iterdir()}
    assert {"linearization.json", *FIGURES} == names
    for name in FIGURES:
        data = (out / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000
    for heading in ("operating point", "quad closed loop", "LQR weights", "margins", "gain sweep"):
        assert heading in stdout
    assert "Infinity" not in (out / "linearization.json").read_text()  # strict JSON


def test_open_loop_and_symbolic(analyzed):
    _, _, content = analyzed
    open_loop = content["quad_open_loop"]
    A, B = np.array(open_loop["A"]), np.array(open_loop["B"])
    assert A.shape == (12, 12) and B.shape == (12, 4)
    assert open_loop["state_names"][9] == "vx" and open_loop["input_names"][0] == "F"
    state, inputs = open_loop["state_names"], open_loop["input_names"]
    mass = 1.64
    assert B[state.index("vz"), inputs.index("F")] == pytest.approx(-1 / mass)
    assert A[state.index("vx"), state.index("theta")] == pytest.approx(9.81)
    np.testing.assert_allclose(open_loop["eigenvalues"], 0.0, atol=1e-12)
    assert content["operating_point"]["thrust_and_torques"][0] == pytest.approx(mass * 9.81)
    assert "B[vz, F] = -1/m" in content["quad_symbolic_linearization"]["nonzero"]


@pytest.mark.parametrize("key", ["quad_closed_loop_eigenvalues", "arm_closed_loop_eigenvalues"])
def test_closed_loop_modes(analyzed, key):
    _, _, content = analyzed
    modes = content[key]
    assert modes["stable"] and all(re < 0 for re, _ in modes["eigenvalues"])
    for mode in modes["modes"]:
        re, im = mode["eigenvalue"]
        assert mode["time_constant_s"] == pytest.approx(-1 / re)
        assert mode["damping_ratio"] == pytest.approx(-re / math.hypot(re, im))
    assert sum(len(v) for v in modes["by_loop"].values()) == len(modes["eigenvalues"])


def test_reported_lqr_weights_reproduce_the_gains(analyzed):
    _, _, content = analyzed
    weights = content["lqr_weights"]
    assert set(weights) == set(GAIN_SETS)
    exact = 0
    for gain_set, entry in weights.items():
        for check in [entry, *entry.get("alternatives", []), *entry.get("joints", {}).values()]:
            if not check["exact"]:
                assert check["Q"] is None and check["reason"]
                continue
            exact += 1
            A, B, K = (np.array(check[name]) for name in ("A", "B", "K"))
            assert check["R"] == 1.0
            gains, _ = LinearQuadraticRegulator(A, B, np.diag(check["Q"]), np.eye(B.shape[1]))
            assert np.max(np.abs(gains - K)) <= 0.5e-4 * (1 + 1e-9), gain_set
    assert exact >= 7
    assert weights["K_z"]["exact"] and not weights["K_arm"]["exact"]
    assert "not symmetric" in weights["K_arm"]["reason"]


def test_margins_and_sweep(analyzed):
    _, _, content = analyzed
    assert set(content["margins"]) == set(LOOPS)
    for entry in content["margins"].values():
        assert entry["closed_loop_stable"] and entry["broken_at"]
        assert entry["delay_margin_s"] == pytest.approx(
            math.radians(entry["phase_margin_deg"]) / entry["crossover_rad_s"]
        )
    assert set(content["gain_sweep"]) == set(GAIN_SETS)
    for sweep in content["gain_sweep"].values():
        assert sweep["scales"][0] == pytest.approx(0.1) and sweep["scales"][-1] == pytest.approx(10)
        predicted = sweep["limits_from_gain_margins"]
        if predicted is not None and predicted["upper"] is not None and predicted["upper"] < 10:
            assert sweep["upper_limit"] == pytest.approx(predicted["upper"], rel=1e-6)


def test_help_explains_every_option():
    code, stdout, _ = _run("analyze", "--help")
    assert code == 0 and "--scenario" in stdout and "--output" in stdout


# ---- bad input -------------------------------------------------------------


def _scenario(tmp_path, old, new):
    text = paper_scenario_path().read_text()
    assert old in text
    path = tmp_path / "bad.yaml"
    path.write_text(text.replace(old, new))
    return path


BAD = {
    "wind_lifts": ("wind_force_N: [0.0, 0.0, 0.0]", "wind_force_N: [0.0, 0.0, -20.0]", "no hover"),
    "wind_past_guard": (
        "wind_force_N: [0.0, 0.0, 0.0]",
        "wind_force_N: [200.0, 0.0, 0.0]",
        "thrust guard",
    ),
    "windy_hover_out_of_reach": (
        "wind_force_N: [0.0, 0.0, 0.0]",
        "wind_force_N: [2.0, 0.0, 0.0]",
        "outside the reach",
    ),
    "rally_out_of_reach": (
        "rally_point_m: [0.5, 0.5, 0.5]",
        "rally_point_m: [3.0, 0, 0.5]",
        "reach",
    ),
    "zero_altitude_gain": ("K_z: [3.1623, 4.0404]", "K_z: [0.0, 0.0]", "cascade_gains.K_z"),
    "zero_yaw_gain": ("K_tau_yaw: [37.4166, 14.3731]", "K_tau_yaw: [0, 0]", "K_tau_yaw"),
    "zero_arm_gains": ("kp: [20.0, 40.0, 20.0]", "kp: [0.0, 0.0, 0.0]", "arm_gains.kp"),
    "rally_velocity_offsets_hover": (
        "rally_velocity_m_per_s: [0.0, 0.0, 0.0]",
        "rally_velocity_m_per_s: [1.0, 0.0, 0.0]",
        "rally_velocity_m_per_s [1.0, 0.0, 0.0]",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input_is_one_line_exit_2(case, tmp_path, capsys):
    old, new, expected = BAD[case]
    path = _scenario(tmp_path, old, new)
    out = tmp_path / "out"
    assert main(["analyze", "--scenario", str(path), "--output", str(out)]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"recovery-drake: error: {path}")
    assert expected in lines[0]
    assert not out.exists() or not any(out.iterdir())


def test_bad_input_has_no_traceback(tmp_path):
    path = _scenario(tmp_path, "wind_force_N: [0.0, 0.0, 0.0]", "wind_force_N: [0, 0, -20.0]")
    code, _, stderr = _run("analyze", "--scenario", str(path), "--output", str(tmp_path / "o"))
    assert code == 2 and "Traceback" not in stderr
    assert len(stderr.strip().splitlines()) == 1 and "leaves no hover" in stderr


def _analyze_edited_paper(tmp_path, capsys, edit: str) -> dict:
    """``analyze`` of the paper scenario with ``edit`` over it: exit 0, silent
    stderr; returns linearization.json."""
    scenario = tmp_path / "edited.yaml"
    scenario.write_text(scenario_to_yaml(LoadScenario(scenario_name="paper", data=edit)))
    code = main(["analyze", "--scenario", str(scenario), "--output", str(tmp_path / "out")])
    _, stderr = capsys.readouterr()
    assert (code, stderr) == (0, ""), stderr
    return json.loads((tmp_path / "out" / "linearization.json").read_text())


@pytest.mark.parametrize(
    "edit, gain_set, loop, stable",
    [
        # An outer loop far faster than the attitude loop it commands: unstable.
        ("cascade_gains: {K_xy: [1.0e6, 1.0e6]}", "K_xy", "x", False),
        ("cascade_gains: {K_tau_roll: [1.0e6, 1.0e6]}", "K_tau_roll", "roll", True),
        (
            "arm_gains: {kp: [1.0e6, 1.0e6, 1.0e6], kd: [1.0e6, 1.0e6, 1.0e6]}",
            "K_arm",
            "joint1",
            True,
        ),
    ],
)
def test_analyze_takes_gains_a_million_times_larger(tmp_path, capsys, edit, gain_set, loop, stable):
    """Gains of [1e6, 1e6] gave a TypeError traceback (an LQR weight needing all 17
    digits) and a numpy overflow warning; warnings are errors here."""
    content = _analyze_edited_paper(tmp_path, capsys, edit)
    check = content["lqr_weights"][gain_set]
    if check.get("exact"):
        assert isinstance(check["significant_digits"], int)
    margins = content["margins"][loop]
    assert margins["closed_loop_stable"] is stable
    # The loop is at least 100 times faster than the paper's (its crossover below).
    assert margins["crossover_rad_s"] > 100 * {"x": 2.89, "roll": 104.3, "joint1": 6.065}[loop]


@pytest.mark.parametrize(
    "edit, gain_set",
    [
        ("cascade_gains: {K_tau_roll: [1.0e-9, 1.0e-9]}", "K_tau_roll"),
        ("arm_gains: {kp: [1.0e-9, 20.0, 20.0]}", "K_arm"),
    ],
)
def test_analyze_takes_gains_a_billion_times_smaller(tmp_path, capsys, edit, gain_set):
    """Gains of 1e-9 made Drake's Riccati solver raise out of the LQR check."""
    check = _analyze_edited_paper(tmp_path, capsys, edit)["lqr_weights"][gain_set]
    assert check["exact"] is False
    assert "Riccati equation has no stabilising solution" in check["reason"]
