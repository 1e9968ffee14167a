"""A sweep's figures, from its rows (one per sample, sweep/engine.py):

- ``figure_success_rate``: the success rate against each varied parameter, in
  bins (or by value, for a choice), with Wilson 95 % intervals;
- ``figure_capture_map``: each sample's start position, coloured by outcome;
- ``figure_distributions``: scope entry and capture times, the relative speed
  at capture, and the misses' closest approach against the capture radius.
"""

import math

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.ticker import MaxNLocator
from scipy.stats import binomtest

# Outcomes that count as a recovery, and each outcome's colour.
SUCCESSES = ("captured", "held")
OUTCOME_COLORS = {
    "held": "tab:green",
    "captured": "tab:green",
    "lost": "tab:orange",
    "missed": "tab:red",
    "diverged": "tab:purple",
    "invalid": "0.6",
}
# A sample whose scenario the validation refused never ran: it counts in no rate.
INVALID = "invalid"
PARAMETER_PREFIX = "param:"
# The sample's own seed is a parameter of every sweep, but not one to plot against.
NOT_PLOTTED = ("random_seed",)
# The success-rate panels' top, above 100 %: a band for the counts, at LABEL_Y.
LABEL_BAND_TOP = 112
LABEL_Y = 105
# At most this many bins along a parameter, and at least this many samples in each.
MAX_BINS = 8
MIN_SAMPLES_PER_BIN = 10
# A numeric parameter with at most this many values is plotted value by value.
MAX_DISCRETE_VALUES = 8


def counted(n: int, noun: str) -> str:
    """``n`` and the noun, singular for one: "1 sample", "2 samples"."""
    return f"{n} {noun}" if n == 1 else f"{n} {noun}s"


def wilson_interval(successes: int, trials: int):
    """The Wilson score interval of a binomial proportion at 95 % (Wilson 1927),
    scipy's ``binomtest(...).proportion_ci(method="wilson")``; (NaN, NaN) for
    no trials."""
    if trials == 0:
        return (math.nan, math.nan)
    interval = binomtest(successes, trials).proportion_ci(confidence_level=0.95, method="wilson")
    return (float(interval.low), float(interval.high))


def varied_parameters(table) -> list:
    """The rows' varied fields by path, in the spec's order (random_seed left out)."""
    return [
        column[len(PARAMETER_PREFIX) :]
        for column in table.columns
        if column.startswith(PARAMETER_PREFIX)
        and column[len(PARAMETER_PREFIX) :] not in NOT_PLOTTED
    ]


def _succeeded(table) -> np.ndarray:
    return table["outcome"].isin(SUCCESSES).to_numpy()


def _is_discrete(values) -> bool:
    numeric = np.issubdtype(np.asarray(values).dtype, np.number)
    return not numeric or len(np.unique(values)) <= MAX_DISCRETE_VALUES


def success_by_parameter(table, path: str) -> list:
    """[(label, x, successes, trials)] along one parameter: by value for a
    choice (or few values), else in equal bins of its range."""
    values = table[PARAMETER_PREFIX + path].to_numpy()
    ok = _succeeded(table)
    if _is_discrete(values):
        groups = []
        for i, value in enumerate(sorted(set(values.tolist()), key=lambda v: (str(type(v)), v))):
            chosen = values == value
            label = f"{value:g}" if isinstance(value, float) else str(value)
            groups.append((label, i, int(ok[chosen].sum()), int(chosen.sum())))
        return groups
    values = values.astype(float)
    bins = max(1, min(MAX_BINS, len(values) // MIN_SAMPLES_PER_BIN))
    edges = np.linspace(values.min(), values.max(), bins + 1)
    which = np.clip(np.searchsorted(edges, values, side="right") - 1, 0, bins - 1)
    return [
        (
            f"{edges[b]:.3g} to {edges[b + 1]:.3g}",
            0.5 * (edges[b] + edges[b + 1]),
            int(ok[which == b].sum()),
            int((which == b).sum()),
        )
        for b in range(bins)
        if (which == b).any()
    ]


def _grid(count: int, width: float = 4.2, height: float = 3.2):
    columns = min(3, max(1, count))
    rows = math.ceil(max(1, count) / columns)
    figure, axes = plt.subplots(
        rows, columns, figsize=(width * columns, height * rows), squeeze=False
    )
    for ax in axes.flat[count:]:
        ax.set_visible(False)
    return figure, list(axes.flat[:count])


def valid_rows(table):
    """The rows of the samples that ran (not ``invalid``)."""
    return table[table["outcome"] != INVALID]


def figure_success_rate(table):
    """The success rate (captured or held) of the valid samples against each
    varied parameter, with Wilson 95 % intervals, beside the whole sweep's."""
    invalid = int((table["outcome"] == INVALID).sum())
    table = valid_rows(table)
    paths = varied_parameters(table)
    figure, axes = _grid(max(1, len(paths)))
    ok = _succeeded(table)
    low, high = wilson_interval(int(ok.sum()), len(ok))
    rate = ok.mean() if len(ok) else math.nan
    for ax, path in zip(axes, paths or [None], strict=True):
        ax.axhspan(100 * low, 100 * high, color="0.85", label="all samples, 95 %")
        ax.axhline(100 * rate, color="0.4", linestyle="--", linewidth=0.8)
        # The band above 100 % holds the samples' counts, clear of the points.
        ax.set_ylim(-2, LABEL_BAND_TOP)
        ax.set_yticks(range(0, 101, 20))
        ax.set_ylabel("success rate (%)")
        if path is None:
            ax.set_title("no varied parameter", fontsize=9)
            continue
        groups = success_by_parameter(table, path) if len(table) else []
        if not groups:
            ax.set_title("no valid sample", fontsize=9)
            ax.set_xlabel(path, fontsize=8)
            continue
        x = np.array([g[1] for g in groups], dtype=float)
        rates = np.array([100 * g[2] / g[3] for g in groups])
        bounds = np.array([wilson_interval(g[2], g[3]) for g in groups]) * 100
        ax.errorbar(
            x,
            rates,
            yerr=np.maximum(0.0, [rates - bounds[:, 0], bounds[:, 1] - rates]),  # rounding
            fmt="o",
            color="tab:blue",
            capsize=3,
            label="Wilson 95 %",
        )
        for xi, (_, _, _, n) in zip(x, groups, strict=True):
            ax.annotate(f"n={n}", (xi, LABEL_Y), fontsize=7, ha="center", color="0.3")
        if _is_discrete(table[PARAMETER_PREFIX + path].to_numpy()):
            ax.set_xticks(x, [g[0] for g in groups], fontsize=8, rotation=20)
            ax.set_xlim(x.min() - 0.5, x.max() + 0.5)
        ax.tick_params(labelsize=8)
        ax.set_xlabel(path, fontsize=8)
    handles, labels = axes[0].get_legend_handles_labels()
    left_out = f"; {counted(invalid, 'invalid sample')} left out" if invalid else ""
    figure.suptitle(
        f"Success rate {100 * rate:.1f} % of {counted(len(ok), 'sample')} "
        f"(Wilson 95 %: {100 * low:.1f} to {100 * high:.1f} %){left_out}"
    )
    figure.tight_layout(rect=(0, 0.05, 1, 0.95))
    figure.legend(handles, labels, loc="lower center", fontsize=7, ncols=2)
    return figure


START_POSITION = "quadrotor_initial_state.position_m"
_AXIS_NAMES = ("x (north, m)", "y (east, m)", "z (down, m)")


def map_axes(table) -> list:
    """The pairs of parameters a capture map plots: the start position's
    north-east and north-down where varied, else the first two numeric ones."""
    paths = varied_parameters(table)
    start = [f"{START_POSITION}[{i}]" for i in range(3)]
    varied = [p for p in start if p in paths]
    if len(varied) >= 2:
        return [(varied[0], other) for other in varied[1:]]
    numeric = [p for p in paths if not _is_discrete(table[PARAMETER_PREFIX + p].to_numpy())]
    return [tuple(numeric[:2])] if len(numeric) >= 2 else []


def _axis_label(path: str) -> str:
    for i, name in enumerate(_AXIS_NAMES):
        if path == f"{START_POSITION}[{i}]":
            return f"start {name}"
    return path


def figure_capture_map(table, rally_point_m=None):  # invalid samples shown grey
    """Each sample at its start (or its first two numeric parameters), coloured
    by outcome; the rally point marked where the axes are the start's."""
    pairs = map_axes(table)
    figure, axes = _grid(max(1, len(pairs)), width=5.0, height=4.4)
    outcomes = table["outcome"].to_numpy()
    for ax, pair in zip(axes, pairs or [None], strict=True):
        if pair is None:
            ax.set_title(
                "no map: fewer than two continuous parameters (a start position, or two "
                "with more than 8 values)",
                fontsize=8,
            )
            continue
        x = table[PARAMETER_PREFIX + pair[0]].to_numpy(dtype=float)
        y = table[PARAMETER_PREFIX + pair[1]].to_numpy(dtype=float)
        for outcome in sorted(set(outcomes), key=lambda o: o not in SUCCESSES):
            chosen = outcomes == outcome
            ax.scatter(
                x[chosen],
                y[chosen],
                s=14 if outcome in SUCCESSES else 22,
                marker="o" if outcome in SUCCESSES else "x",
                color=OUTCOME_COLORS.get(outcome, "k"),
                label=f"{outcome} ({int(chosen.sum())})",
                linewidths=1.0,
            )
        if rally_point_m is not None and all(p.startswith(START_POSITION) for p in pair):
            i, j = (int(p[-2]) for p in pair)
            ax.plot(rally_point_m[i], rally_point_m[j], "k*", markersize=12, label="rally point")
        ax.set_xlabel(_axis_label(pair[0]), fontsize=9)
        ax.set_ylabel(_axis_label(pair[1]), fontsize=9)
        if pair[1] == f"{START_POSITION}[2]":
            ax.invert_yaxis()  # z points down: up is up on the page
        ax.legend(fontsize=7, loc="best")
    figure.suptitle("Capture map: where each sample started, and how it ended")
    figure.tight_layout()
    return figure


def figure_distributions(table, capture_radius_m: float = None):
    """Histograms of the scope entry and capture times, of the relative speed at
    capture, and of the closest approach of the samples that were not recovered."""
    figure, axes = plt.subplots(1, 3, figsize=(13.5, 3.6))
    swept_radius = f"{PARAMETER_PREFIX}capture_radius_m" in table.columns
    radii = (
        sorted(set(valid_rows(table)[f"{PARAMETER_PREFIX}capture_radius_m"].tolist()))
        if swept_radius
        else [capture_radius_m]
        if capture_radius_m is not None
        else []
    )
    table = valid_rows(table)
    ok = _succeeded(table)
    entry = table["scope_entry_time_s"].to_numpy(dtype=float)
    capture = table["capture_time_s"].to_numpy(dtype=float)
    times = [v[np.isfinite(v)] for v in (entry, capture)]
    if any(t.size for t in times):
        axes[0].hist(
            [t for t in times],
            bins=30,
            label=[f"scope entry ({times[0].size})", f"capture ({times[1].size})"],
            color=["tab:blue", "tab:green"],
            histtype="stepfilled",
            alpha=0.6,
        )
        axes[0].legend(fontsize=7)
    axes[0].set_xlabel("time (s)")
    axes[0].set_ylabel("samples")
    axes[0].set_title("When the quadrotor entered the reach, and was caught", fontsize=9)
    speed = table["relative_speed_at_capture_m_per_s"].to_numpy(dtype=float)
    speed = speed[np.isfinite(speed)]
    if speed.size:
        axes[1].hist(speed, bins=30, color="tab:green", alpha=0.7)
        axes[1].axvline(np.median(speed), color="k", linestyle="--", linewidth=0.8)
        axes[1].set_title(
            f"Relative speed at capture (median {np.median(speed):.3f} m/s)", fontsize=9
        )
    else:
        axes[1].set_title("no capture", fontsize=9)
    axes[1].set_xlabel("|v_tip - v_quadrotor| at capture (m/s)")
    miss = table["closest_approach_m"].to_numpy(dtype=float)[~ok]
    miss = miss[np.isfinite(miss)]
    if miss.size:
        axes[2].hist(100 * miss, bins=30, color="tab:red", alpha=0.7)
        axes[2].set_title(
            f"Closest approach of the {counted(miss.size, 'sample')} not recovered", fontsize=9
        )
    elif len(table) == 1:
        axes[2].set_title("the 1 valid sample was recovered", fontsize=9)
    elif len(table):
        axes[2].set_title(f"all {len(table)} valid samples were recovered", fontsize=9)
    else:
        axes[2].set_title("no valid sample", fontsize=9)
    for i, radius in enumerate(radii[:MAX_DISCRETE_VALUES]):
        axes[2].axvline(
            100 * radius,
            color="tab:green",
            linestyle="-.",
            label="capture radius" + (" (swept)" if swept_radius else "") if i == 0 else None,
        )
    if radii:
        axes[2].legend(fontsize=7)
    axes[2].set_xlabel("miss distance: closest tip to quadrotor (cm)")
    for ax in axes:
        # Counts of samples: whole numbers on the axis.
        ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    figure.tight_layout()
    return figure


# The figures a sweep's report holds, by file name.
SWEEP_FIGURES = ("success_rate.png", "capture_map.png", "distributions.png")


def sweep_figures(table, base=None) -> dict:
    """Every sweep figure by file name; ``base`` (the base Scenario) gives the
    rally point and the capture radius."""
    rally = None if base is None else list(base.rally_point_m)
    radius = None if base is None else base.capture_radius_m
    return {
        "success_rate.png": figure_success_rate(table),
        "capture_map.png": figure_capture_map(table, rally),
        "distributions.png": figure_distributions(table, radius),
    }
