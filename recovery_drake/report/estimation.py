"""How well the Kalman filter knew where the quadrotor was: errors by phase, NEES.

Each figure names the window it is measured over, in the run's logged rows
(every log period; each row after its instant's updates, systems/simulator.py):

- ``satellite``: from SATELLITE_FROM_S, once the prior's error (1 m sigma) has
  given way to the fixes, to the camera's first sample;
- ``camera``: from the camera's first sample to the capture (or the end);
- ``after_capture``: from the capture to the end (held, with a gripper), when
  the quadrotor was caught.

The position NEES is e^T P^-1 e with P the filter's diagonal position
covariance (its logged sigmas), over [SATELLITE_FROM_S, end]; a consistent
filter averages 3 (chi-squared, 3 degrees of freedom), and 95 % of its
instants lie below the chi-squared 95 % point (Bar-Shalom, Li, Kirubarajan
2001, section 5.4).
"""

import math

import numpy as np
from scipy.stats import chi2

from recovery_drake.model.state import POSITION, Estimate, VisionMeasurement
from recovery_drake.systems.simulation import RunResult

# Where the satellite phase's window starts (s): the prior has decayed.
SATELLITE_FROM_S = 0.5
# The position's degrees of freedom in the NEES.
_DOF = 3


def _phase(times, error, start, stop) -> dict | None:
    """The rms and largest error per axis (mm) over rows in [start, stop)."""
    rows = (times >= start) & (times < stop)
    if not rows.any():
        return None
    window = error[rows]
    return {
        "window_s": [float(start), float(stop)],
        "rows": int(rows.sum()),
        "rms_mm": [float(v) for v in 1e3 * np.sqrt(np.mean(window**2, axis=0))],
        "max_mm": float(1e3 * np.linalg.norm(window, axis=1).max()),
    }


def estimation_errors(result: RunResult) -> dict | None:
    """The filter's position errors by phase and its NEES (module doc); None
    for a run on the exact state (``sensing.model: exact``)."""
    if result.scenario.sensing.model != "estimated":
        return None
    times = result.times
    estimate = Estimate(result.signals["estimate"].T)
    p_est = np.column_stack([estimate.x_est, estimate.y_est, estimate.z_est])
    sigma = np.column_stack([estimate.sigma_x, estimate.sigma_y, estimate.sigma_z])
    error = p_est - result.quadrotor_state[:, POSITION]
    vision = VisionMeasurement(result.signals["vision_measurement"].T)
    seen = np.flatnonzero(vision.vis_valid > 0.5)
    end = float(times[-1]) + 1e-9
    camera_from = float(times[seen[0]]) if seen.size else end
    caught = result.capture_time_s
    camera_to = caught if math.isfinite(caught) else end
    phases = {
        "satellite": _phase(times, error, SATELLITE_FROM_S, camera_from),
        "camera": _phase(times, error, camera_from, camera_to),
        "after_capture": _phase(times, error, caught, end) if math.isfinite(caught) else None,
    }
    rows = times >= SATELLITE_FROM_S
    nees = np.sum((error[rows] / sigma[rows]) ** 2, axis=1)
    phases["position_nees"] = {
        "window_s": [SATELLITE_FROM_S, float(times[-1])],
        "mean": float(nees.mean()),
        "expected": float(_DOF),
        "within_95_percent": float(np.mean(nees <= chi2.ppf(0.95, _DOF))),
    }
    return phases
