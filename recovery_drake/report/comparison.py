"""Strategies compared on the same samples: the table and the figures.

Each strategy's rows come from one sweep of the same spec (sweep/compare.py),
so row ``index`` is the same sample (start, wind, turbulence, sensor noise)
under each strategy.  The table gives each strategy's success rate with its
Wilson 95 % interval, the capture's delay after the scope entry, the relative
speed at the capture and the peak joint torques; ``paired_counts`` gives,
against a reference strategy, the samples only one of the two recovered and
the exact McNemar test on them (the comparison of two rates on paired samples).
"""

import math

import matplotlib.pyplot as plt
import numpy as np

from recovery_drake.report.sweep_figures import (
    INVALID,
    SUCCESSES,
    wilson_interval,
)

COMPARISON_FIGURES = (
    "success_rate.png",
    "capture_delay.png",
    "relative_speed.png",
    "peak_torques.png",
)
TORQUE_COLUMNS = tuple(f"max_abs_joint_torque_{j}_Nm" for j in (1, 2, 3))


def _valid(table):
    return table[table["outcome"] != INVALID]


def captured_before_entry(table) -> np.ndarray:
    """Whether each sample was captured before its scope entry (or with none).

    The predictive planner's tip can reach the quadrotor while it is still
    just outside the reach; a sweep stopped at that capture has no entry time.
    """
    capture = table["capture_time_s"].to_numpy(dtype=float)
    entry = table["scope_entry_time_s"].to_numpy(dtype=float)
    return np.isfinite(capture) & ~(entry <= capture)


def capture_delays(table) -> np.ndarray:
    """Capture time minus scope entry time (s) of the samples captured; a
    capture before the entry (captured_before_entry) counts as 0 s."""
    capture = table["capture_time_s"].to_numpy(dtype=float)
    entry = table["scope_entry_time_s"].to_numpy(dtype=float)
    delay = np.where(captured_before_entry(table), 0.0, capture - entry)
    return delay[np.isfinite(capture)]


def _quantile(values, q):
    values = np.asarray(values, float)
    values = values[np.isfinite(values)]
    return float(np.quantile(values, q)) if values.size else math.nan


def strategy_row(name: str, table) -> dict:
    """One strategy's line of the comparison table."""
    valid = _valid(table)
    successes = int(valid["outcome"].isin(SUCCESSES).sum())
    low, high = wilson_interval(successes, len(valid))
    delays = capture_delays(valid)
    speeds = valid["relative_speed_at_capture_m_per_s"].to_numpy(dtype=float)
    row = {
        "strategy": name,
        "samples": len(table),
        "valid_samples": len(valid),
        "successes": successes,
        "success_rate": successes / len(valid) if len(valid) else math.nan,
        "wilson_95_low": low,
        "wilson_95_high": high,
        "captured_before_entry": int(captured_before_entry(valid).sum()),
        "capture_delay_median_s": _quantile(delays, 0.5),
        "capture_delay_p95_s": _quantile(delays, 0.95),
        "relative_speed_median_m_per_s": _quantile(speeds, 0.5),
        "relative_speed_p95_m_per_s": _quantile(speeds, 0.95),
    }
    for j, column in enumerate(TORQUE_COLUMNS, start=1):
        row[f"peak_torque_{j}_max_Nm"] = float(valid[column].max()) if len(valid) else math.nan
    row["wall_time_median_s"] = _quantile(valid["wall_time_s"], 0.5)
    return row


def comparison_table(tables: dict):
    """A pandas DataFrame, one strategy per row (strategy_row), in the given order."""
    import pandas

    return pandas.DataFrame([strategy_row(name, table) for name, table in tables.items()])


def paired_counts(reference, other) -> dict:
    """The samples both strategies ran, and which recovered: with the exact
    McNemar test (a two-sided binomial test on the samples only one recovered)."""
    from scipy.stats import binomtest

    left = _valid(reference).set_index("index")["outcome"].isin(SUCCESSES)
    right = _valid(other).set_index("index")["outcome"].isin(SUCCESSES)
    both_ran = left.index.intersection(right.index)
    left, right = left.loc[both_ran], right.loc[both_ran]
    only_reference = int((left & ~right).sum())
    only_other = int((~left & right).sum())
    discordant = only_reference + only_other
    p_value = binomtest(only_other, discordant, 0.5).pvalue if discordant else 1.0
    return {
        "paired_samples": len(both_ran),
        "both_recovered": int((left & right).sum()),
        "only_reference_recovered": only_reference,
        "only_other_recovered": only_other,
        "neither_recovered": int((~left & ~right).sum()),
        "mcnemar_exact_p_value": float(p_value),
    }


def markdown_table(table) -> str:
    """The comparison table as Markdown: the figures a reader compares."""
    lines = [
        "| strategy | samples | recovered | success rate | Wilson 95 % | capture after entry "
        "(median, p95; before it: 0 s) | relative speed (median, p95) | peak torques (N m) |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for _, row in table.iterrows():
        torques = ", ".join(f"{row[f'peak_torque_{j}_max_Nm']:.1f}" for j in (1, 2, 3))
        lines.append(
            f"| {row['strategy']} | {row['valid_samples']} | {row['successes']} | "
            f"{100 * row['success_rate']:.1f} % | {100 * row['wilson_95_low']:.1f} to "
            f"{100 * row['wilson_95_high']:.1f} % | {row['capture_delay_median_s']:.2f} s, "
            f"{row['capture_delay_p95_s']:.2f} s ({row['captured_before_entry']} before) | "
            f"{row['relative_speed_median_m_per_s']:.2f}, "
            f"{row['relative_speed_p95_m_per_s']:.2f} m/s | {torques} |"
        )
    return "\n".join(lines) + "\n"


def _colors(names):
    cycle = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    return {name: cycle[i % len(cycle)] for i, name in enumerate(names)}


def figure_success_rates(table):
    """Each strategy's success rate with its Wilson 95 % interval."""
    figure, ax = plt.subplots(figsize=(1.6 + 1.4 * len(table), 3.6))
    colors = _colors(table["strategy"])
    x = np.arange(len(table))
    rates = 100 * table["success_rate"].to_numpy(dtype=float)
    low = 100 * table["wilson_95_low"].to_numpy(dtype=float)
    high = 100 * table["wilson_95_high"].to_numpy(dtype=float)
    ax.bar(x, rates, color=[colors[n] for n in table["strategy"]], alpha=0.75)
    ax.errorbar(
        x,
        rates,
        yerr=np.maximum(0.0, [rates - low, high - rates]),
        fmt="none",
        ecolor="k",
        capsize=4,
    )
    for xi, rate, n in zip(x, rates, table["valid_samples"], strict=True):
        ax.annotate(f"{rate:.1f} %\nn={n}", (xi, 2), ha="center", fontsize=8, color="k")
    ax.set_xticks(x, table["strategy"])
    ax.set_ylim(0, 104)
    ax.set_ylabel("recovered (%)")
    ax.set_title("Success rate on the same samples")
    ax.set_xlabel("error bars: Wilson 95 % interval", fontsize=8)
    figure.tight_layout()
    return figure


def _box(ax, tables, values_of, ylabel, title, reference=None):
    names = list(tables)
    data = [values_of(tables[name]) for name in names]
    colors = _colors(names)
    shown = [d if d.size else np.array([np.nan]) for d in data]
    parts = ax.boxplot(shown, tick_labels=names, patch_artist=True, showfliers=True)
    for patch, name in zip(parts["boxes"], names, strict=True):
        patch.set_facecolor(colors[name])
        patch.set_alpha(0.6)
    for i, d in enumerate(data, start=1):
        ax.annotate(
            f"n={d.size}",
            (i, 0),
            xycoords=("data", "axes fraction"),
            xytext=(0, 3),
            textcoords="offset points",
            ha="center",
            fontsize=7,
        )
    if reference is not None:
        value, label = reference
        ax.axhline(value, color="0.3", linestyle="--", linewidth=0.9, label=label)
        ax.legend(fontsize=8, loc="upper right")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)


def figure_capture_delays(tables):
    """The capture's delay after the scope entry, per strategy (captured samples)."""
    figure, ax = plt.subplots(figsize=(1.6 + 1.4 * len(tables), 3.6))
    _box(
        ax,
        tables,
        lambda t: capture_delays(_valid(t)),
        "capture - scope entry (s)",
        "Capture after the quadrotor enters the reach\n(a capture before the entry: 0 s)",
    )
    figure.tight_layout()
    return figure


def figure_relative_speeds(tables, limit_m_per_s: float = None):
    """The tip-to-quadrotor speed at the capture, per strategy."""
    figure, ax = plt.subplots(figsize=(1.6 + 1.4 * len(tables), 3.6))

    def speeds(table):
        values = _valid(table)["relative_speed_at_capture_m_per_s"].to_numpy(dtype=float)
        return values[np.isfinite(values)]

    reference = None
    if limit_m_per_s is not None:
        reference = (limit_m_per_s, f"soft catch {limit_m_per_s:g} m/s")
    _box(
        ax,
        tables,
        speeds,
        "|v_tip - v_quad| at capture (m/s)",
        "Relative speed at the capture",
        reference,
    )
    figure.tight_layout()
    return figure


def figure_peak_torques(tables, limit_Nm: float = None):
    """Each joint's peak |torque| per sample, per strategy."""
    figure, axes = plt.subplots(1, 3, figsize=(3.0 + 2.6 * len(tables), 3.6), sharey=True)
    for j, (ax, column) in enumerate(zip(axes, TORQUE_COLUMNS, strict=True), start=1):
        reference = None if limit_Nm is None else (limit_Nm, f"limit {limit_Nm:g} N m")
        _box(
            ax,
            tables,
            lambda t, c=column: _valid(t)[c].to_numpy(dtype=float),
            "peak |torque| (N m)" if j == 1 else "",
            f"joint {j}",
            reference,
        )
    figure.suptitle("Peak joint torques per sample")
    figure.tight_layout()
    return figure


def comparison_figures(tables, table, base=None) -> dict:
    """The comparison's figures by file name (COMPARISON_FIGURES).

    ``base``: the spec's base scenario, for the soft-catch speed limit (with a
    gripper) on the relative-speed figure.
    """
    limit = None
    if base is not None and base.grasp.is_on():
        limit = base.grasp.max_capture_speed_m_per_s
    return {
        "success_rate.png": figure_success_rates(table),
        "capture_delay.png": figure_capture_delays(tables),
        "relative_speed.png": figure_relative_speeds(tables, limit),
        "peak_torques.png": figure_peak_torques(tables, effort_limit_Nm(base)),
    }


def effort_limit_Nm(base=None) -> float:
    """The arm's largest joint effort limit (the URDF's), drawn on the torque figure."""
    from recovery_drake.systems.arm_plant import MakeArmPlant

    X_NA = None if base is None else base.arm_mount.GetDeterministicValue()
    return float(np.max(MakeArmPlant(X_NA).GetEffortUpperLimits()))
