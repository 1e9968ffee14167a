"""The paper's section 4 beside a run: its parameters, its words, our numbers.

The paper's text carries no images, so its Fig. 4 and Fig. 5 are known here
only by what it says of them; this module keeps those sentences and the
numbers of section 4.1, and lays them beside a run as tables and HTML.  The
reproduction notebook (notebooks/reproduction.ipynb) is made of these calls.
"""

import base64
import html
import io
import math

import numpy as np

from recovery_drake.model.state import JOINT_ANGLES
from recovery_drake.report.summary import summarize
from recovery_drake.scenario import Scenario
from recovery_drake.systems.arm_plant import ARM_MODEL_NAME, MakeArmPlant, link_lengths_from_plant
from recovery_drake.systems.simulation import RunResult

PAPER_CITATION = (
    "J. Jiang, H. Liu, B. Yuan, X. Wang, B. Liang, A New Concept of UAV Recovering System, 2019"
)

# Section 4.1, as printed: each figure's caption and what the text says of it.
# tests/test_reproduction.py holds these to the paper's words, shipped with
# their citation in tests/data/paper_quotes.txt.
PAPER_FIGURE_4_TEXT = (
    "Fig. 4. The positions vs. time of the system components. "
    "[...] The quadrotor enters the manipulator's scope at about 3rd second, and "
    "triggers the actuation of the manipulator, then the quadrotor settles at about 8th "
    "second. And the manipulator carries on pursuing the CoM of the quadrotor, and the "
    "tip of it finally reaches the CoM of the quadrotor at about 10th second (Fig. 5)."
)
PAPER_FIGURE_5_TEXT = (
    "Fig. 5. Angles in the system. This figure shows the angles vs. time of the "
    "quadrotor and the manipulator. The quadrotor settles at about 5th second. As the "
    "manipulator has a limited scope, the joints start at about 3rd second when the "
    "quadrotor enters its scope, and as the tip of the manipulator reaches the "
    "multi-copter's CoM, the joints' angles of the manipulator converge."
)

# Section 4.1's numbers: (parameter, unit, the paper's value).
_ALUMINIUM_KG_PER_M3 = 2700.0
PAPER_PARAMETERS = (
    ("quadrotor mass m", "kg", (1.64,)),
    ("quadrotor arm length l", "m", (0.4,)),
    ("quadrotor inertia Ixx, Iyy, Izz", "kg m^2", (0.044, 0.044, 0.088)),
    ("rotor inertia Jr", "kg m^2", (90e-6,)),
    ("initial angles phi, theta, psi", "rad", (0.5, 0.5, 0.0)),
    ("initial angular velocity", "rad/s", (0.0, 0.0, 0.0)),
    ("initial position x, y, z", "m", (2.657, 2.0, 3.0)),
    ("initial velocity", "m/s", (0.0, 0.0, 0.0)),
    ("desired position (rally point)", "m", (0.5, 0.5, 0.5)),
    ("desired velocity", "m/s", (0.0, 0.0, 0.0)),
    ("K_z", "", (3.1623, 4.0404)),
    ("K_xy (each axis)", "", (0.25, 0.4195)),
    ("K_tau roll", "", (12.2474, 4.5911)),
    ("K_tau pitch", "", (12.2474, 4.5911)),
    ("K_tau yaw", "", (37.4166, 14.3731)),
    ("K_arm proportional (joints 1-3)", "", (20.0, 40.0, 20.0)),
    ("K_arm derivative (joints 1-3)", "", (6.0, 15.0, 6.0)),
    ("arm initial angles", "rad", (0.0, 0.0, 0.0)),
    ("link lengths l1, l2, l3", "m", (0.5, 0.5, 0.5)),
    (
        "link masses (2700 kg/m^3: cylinder r 0.03, cuboids 0.05 x 0.05)",
        "kg",
        (
            _ALUMINIUM_KG_PER_M3 * math.pi * 0.03**2 * 0.5,
            _ALUMINIUM_KG_PER_M3 * 0.05 * 0.05 * 0.5,
            _ALUMINIUM_KG_PER_M3 * 0.05 * 0.05 * 0.5,
        ),
    ),
)


def scenario_parameters(scenario: Scenario) -> dict:
    """The values a scenario (and the arm model it mounts) gives each PAPER_PARAMETERS row."""
    X_NA = scenario.arm_mount.GetDeterministicValue()
    plant = MakeArmPlant(X_NA)
    instance = plant.GetModelInstanceByName(ARM_MODEL_NAME)
    masses = tuple(plant.GetBodyByName(f"link{i}", instance).default_mass() for i in (1, 2, 3))
    quadrotor, state, gains = scenario.quadrotor, scenario.quadrotor_initial_state, scenario
    return {
        "quadrotor mass m": (quadrotor.mass_kg,),
        "quadrotor arm length l": (quadrotor.arm_length_m,),
        "quadrotor inertia Ixx, Iyy, Izz": (
            quadrotor.Ixx_kg_m2,
            quadrotor.Iyy_kg_m2,
            quadrotor.Izz_kg_m2,
        ),
        "rotor inertia Jr": (quadrotor.Jr_kg_m2,),
        "initial angles phi, theta, psi": tuple(state.euler_angles_rad),
        "initial angular velocity": tuple(state.body_rates_rad_per_s),
        "initial position x, y, z": tuple(state.position_m),
        "initial velocity": tuple(state.velocity_m_per_s),
        "desired position (rally point)": tuple(scenario.rally_point_m),
        "desired velocity": tuple(scenario.rally_velocity_m_per_s),
        "K_z": tuple(gains.cascade_gains.K_z),
        "K_xy (each axis)": tuple(gains.cascade_gains.K_xy),
        "K_tau roll": tuple(gains.cascade_gains.K_tau_roll),
        "K_tau pitch": tuple(gains.cascade_gains.K_tau_pitch),
        "K_tau yaw": tuple(gains.cascade_gains.K_tau_yaw),
        "K_arm proportional (joints 1-3)": tuple(scenario.arm_gains.kp),
        "K_arm derivative (joints 1-3)": tuple(scenario.arm_gains.kd),
        "arm initial angles": tuple(scenario.arm_initial_positions_rad),
        "link lengths l1, l2, l3": link_lengths_from_plant(plant),
        "link masses (2700 kg/m^3: cylinder r 0.03, cuboids 0.05 x 0.05)": masses,
    }


def _numbers(values) -> str:
    text = ", ".join(f"{value:.6g}" for value in values)
    return f"[{text}]" if len(values) > 1 else text


def parameter_rows(scenario: Scenario) -> list:
    """Rows (parameter, unit, paper, this scenario, same?) for section 4.1.

    "same" compares to 1e-6 relative (the link masses are recomputed from
    the paper's geometry and density, and read back from the parsed URDF).
    """
    ours = scenario_parameters(scenario)
    rows = []
    for name, unit, paper in PAPER_PARAMETERS:
        value = ours[name]
        same = len(value) == len(paper) and np.allclose(value, paper, rtol=1e-6, atol=1e-12)
        rows.append((name, unit, _numbers(paper), _numbers(value), "yes" if same else "no"))
    return rows


def _first_motion_time(result: RunResult, threshold_rad: float = 0.01) -> float:
    """First logged time a joint is more than threshold_rad from its start."""
    angles = result.arm_state[:, JOINT_ANGLES]
    moved = np.any(np.abs(angles - angles[0]) > threshold_rad, 1)
    indices = np.flatnonzero(moved)
    return float(result.times[indices[0]]) if indices.size else math.nan


def timeline_rows(result: RunResult) -> list:
    """Rows (event, the paper, this run) of section 4's timeline."""
    summary = summarize(result)
    tolerance_cm = 100 * summary["settle_tolerance_m"]
    radius_cm = 100 * summary["capture_radius_m"]

    def seconds(value):
        return (
            "not within the run" if value is None or not math.isfinite(value) else f"{value:.2f} s"
        )

    tolerance = f"within {tolerance_cm:g} cm"
    return [
        (
            "quadrotor enters the arm's scope",
            "about 3rd second",
            seconds(summary["scope_entry_time_s"]),
        ),
        (
            "arm joints start to move (> 0.01 rad)",
            "about 3rd second",
            seconds(_first_motion_time(result)),
        ),
        (
            f"quadrotor settles ({tolerance} of the rally point)",
            "about 8th second (Fig. 4 text); about 5th second (Fig. 5 text)",
            seconds(summary["quad_settle_time_s"]),
        ),
        (
            f"tip reaches the centre of mass ({tolerance})",
            "about 10th second",
            seconds(summary["tip_converged_time_s"]),
        ),
        (
            "tip within 1 mm of the centre of mass",
            "not reported",
            seconds(summary["tip_converged_1mm_time_s"]),
        ),
        (
            f"capture (tip within {radius_cm:g} cm, assumption 8)",
            "not reported",
            seconds(summary["capture_time_s"]),
        ),
        (
            "tip error at the end",
            "not reported",
            f"{1000 * summary['final_tip_error_m']:.3f} mm at {summary['duration_s']:g} s",
        ),
    ]


def markdown_table(header: tuple, rows: list) -> str:
    """A GitHub-flavoured Markdown table."""

    def line(cells):
        return "| " + " | ".join(str(cell).replace("|", "\\|") for cell in cells) + " |"

    return "\n".join([line(header), line(["---"] * len(header))] + [line(row) for row in rows])


def figure_png_base64(figure, dpi: int = 100) -> str:
    """A matplotlib figure as base64-encoded PNG."""
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=dpi)
    return base64.b64encode(buffer.getvalue()).decode("ascii")


def figure_beside_paper_html(figure, paper_text: str, title: str) -> str:
    """Our figure on the left and what the paper says of its own on the right.

    Args:
        figure: a matplotlib figure (report/figures.figure4_positions, ...).
        paper_text: the paper's caption and sentences (PAPER_FIGURE_4_TEXT, ...).
        title: a heading for the pair.

    Returns:
        A self-contained HTML fragment (the PNG is inline).
    """
    image = figure_png_base64(figure)
    return (
        f"<h4>{html.escape(title)}</h4>"
        '<div style="display:flex;gap:1.5em;align-items:flex-start;flex-wrap:wrap">'
        f'<img style="max-width:60%;min-width:320px" alt="{html.escape(title)}" '
        f'src="data:image/png;base64,{image}"/>'
        '<div style="flex:1;min-width:240px"><p><b>The paper (its text carries no image):'
        f"</b></p><blockquote>{html.escape(paper_text)}</blockquote>"
        f"<p><i>{html.escape(PAPER_CITATION)}, section 4.</i></p></div></div>"
    )


def animation_iframe_html(static_html: str, height_px: int = 520) -> str:
    """Embeds a Meshcat page (Meshcat.StaticHtml) as an iframe, inline.

    The page goes into the iframe's ``srcdoc``, so the notebook's output holds
    the whole animation and plays without a Meshcat server.
    """
    # Wrapped in a div: IPython's HTML warns about output that starts with <iframe.
    return (
        f'<div><iframe srcdoc="{html.escape(static_html, quote=True)}" '
        f'style="width:100%;height:{int(height_px)}px;border:1px solid #ccc"></iframe></div>'
    )
