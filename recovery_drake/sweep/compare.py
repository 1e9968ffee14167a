"""Strategies compared on one sweep's samples (``recovery-drake compare``).

Each strategy runs the spec's samples as a sweep of its own, the spec with its
``strategy`` set (scenario/strategies.py), into ``DIR/<strategy>/``: every
sweep's guarantees hold (rows written whole as they land, resume, a folder tied
to its spec), and row ``index`` is the same sample under every strategy (its
draws and its random_seed come from the spec's seed and the index alone).
``DIR/comparison/`` then holds the table and the figures (report/comparison.py),
replaced as one set.
"""

import contextlib
import dataclasses
import json
import math
from pathlib import Path

from recovery_drake.report.comparison import (
    COMPARISON_FIGURES,
    comparison_figures,
    comparison_table,
    markdown_table,
    paired_counts,
)
from recovery_drake.report.output_set import check_only_outputs
from recovery_drake.scenario.schema import ScenarioError
from recovery_drake.scenario.strategies import check_strategy_name
from recovery_drake.scenario.sweep_spec import SweepSpec, base_scenario, check_sweep_spec
from recovery_drake.sweep.engine import (
    check_run_arguments,
    check_workers,
    local_client,
    run_sweep,
)

COMPARISON_FOLDER = "comparison"
COMPARISON_FILES = ("table.csv", "table.md", "comparison.json") + COMPARISON_FIGURES
# The strategy every other is tested against, when it is compared.
REFERENCE_STRATEGY = "paper"


def parse_strategies(text) -> list:
    """``"paper,predictive"`` -> ["paper", "predictive"], each a known strategy, once."""
    if not isinstance(text, str) or not text.strip():
        raise ScenarioError("--strategies: give one or more strategies, e.g. paper,predictive")
    names = [name.strip() for name in text.split(",")]
    for name in names:
        check_strategy_name(name, "--strategies: each strategy")
    repeated = sorted({name for name in names if names.count(name) > 1})
    if repeated:
        raise ScenarioError(f"--strategies: {', '.join(repeated)} is given twice")
    return names


def _check_folder(output_dir: Path, strategies: list) -> None:
    """Refuses a comparison folder holding anything but these strategies' sweeps
    and the comparison: another strategy's rows would be mixed with these."""
    if not output_dir.exists():
        return
    if not output_dir.is_dir():
        raise ScenarioError(f"{output_dir}: is not a folder")
    allowed = set(strategies) | {COMPARISON_FOLDER}
    # Each folder's lock and staging names beside it (report/output_set.py).
    hidden = tuple(f".{name}." for name in allowed)
    foreign = sorted(
        p.name
        for p in output_dir.iterdir()
        if p.name not in allowed and not p.name.startswith(hidden)
    )
    if foreign:
        # A foreign sweep's folder is named, not its hidden lock beside it.
        visible = [name for name in foreign if not name.startswith(".")] or foreign
        shown = ", ".join(visible[:3]) + (", ..." if len(visible) > 3 else "")
        raise ScenarioError(
            f"{output_dir}: holds {shown}, not part of a comparison of "
            f"{', '.join(strategies)}: use another --output, or remove them"
        )


def strategy_spec(spec: SweepSpec, strategy: str) -> SweepSpec:
    """The spec with a strategy applied to its base scenario."""
    return dataclasses.replace(spec, strategy=strategy)


def run_comparison(
    spec: SweepSpec,
    strategies,
    client=None,
    *,
    output_dir,
    workers: int = None,
    serial: bool = False,
    resume: bool = False,
    progress=None,
) -> dict:
    """Runs the spec's samples under each strategy; returns their rows by strategy.

    Args:
        spec: a SweepSpec (LoadSweepSpec); its own ``strategy`` is replaced.
        strategies: strategy names (scenario/strategies.py), in the table's order.
        client: a dask.distributed Client; None starts one LocalCluster of
            ``workers`` processes for all the strategies (unless ``serial``).
        output_dir: DIR: each strategy's sweep lands in ``DIR/<strategy>/``.
        resume: run only the samples each strategy's folder does not hold yet.
        progress: as run_sweep's (one bar per strategy).

    Returns:
        {strategy: DataFrame of its rows, by index}.
    """
    check_sweep_spec(spec)
    check_run_arguments(
        client=client,
        output_dir=output_dir,
        workers=workers,
        serial=serial,
        resume=resume,
        progress=progress,
    )
    if output_dir is None:
        raise ScenarioError("output_dir: a comparison writes each strategy's rows; give a folder")
    strategies = list(strategies)
    if not strategies:
        raise ScenarioError("strategies: give one or more")
    parse_strategies(",".join(strategies))
    output_dir = Path(output_dir)
    _check_folder(output_dir, strategies)
    # DIR/comparison is replaced as a set at the end: refuse it now, not hours on.
    check_only_outputs(output_dir / COMPARISON_FOLDER, COMPARISON_FILES)
    for name in strategies:
        check_sweep_spec(strategy_spec(spec, name), f"strategy {name}")
    with contextlib.ExitStack() as stack:
        if client is None and not serial:
            client = stack.enter_context(local_client(check_workers(workers)))
        return {
            name: run_sweep(
                strategy_spec(spec, name),
                client,
                output_dir=output_dir / name,
                serial=serial,
                resume=resume,
                progress=progress,
                label=name,
            )
            for name in strategies
        }


def comparison_summary(tables: dict, spec: SweepSpec) -> dict:
    """comparison.json: the table's rows, and each strategy against the paper's."""
    table = comparison_table(tables)
    rows = json.loads(table.to_json(orient="records"))
    summary = {
        "spec": {"base": spec.base, "samples": spec.samples, "seed": spec.seed},
        "strategies": rows,
    }
    if REFERENCE_STRATEGY in tables:
        summary["against_" + REFERENCE_STRATEGY] = {
            name: paired_counts(tables[REFERENCE_STRATEGY], rows_of)
            for name, rows_of in tables.items()
            if name != REFERENCE_STRATEGY
        }
    return summary


def write_comparison(tables: dict, spec: SweepSpec, output_dir) -> dict:
    """Writes DIR/comparison/ (table.csv, table.md, comparison.json, the figures)."""
    import matplotlib.pyplot as plt

    from recovery_drake.report.output_set import output_set

    table = comparison_table(tables)
    summary = comparison_summary(tables, spec)
    with output_set(Path(output_dir) / COMPARISON_FOLDER, COMPARISON_FILES) as staging:
        table.to_csv(staging / "table.csv", index=False)
        (staging / "table.md").write_text(markdown_table(table), encoding="utf-8")
        (staging / "comparison.json").write_text(
            json.dumps(_finite(summary), indent=2, allow_nan=False) + "\n", encoding="utf-8"
        )
        for name, figure in comparison_figures(tables, table, base_scenario(spec)).items():
            figure.savefig(staging / name, dpi=110)
            plt.close(figure)
    return summary


def _finite(value):
    """JSON has no NaN: a number that is not finite is written null."""
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_finite(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
