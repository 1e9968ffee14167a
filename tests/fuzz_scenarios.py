"""Seeded malformed scenario files, and a driver that feeds them to the command.

``malformed_scenarios(seed, count)`` derives each file from paper.yaml by one or
two mutations, every one of which makes the file invalid on its own (a wrong
type, a number out of its domain, a wrong length, an unknown or repeated key,
broken YAML, an alias, deep nesting, a YAML 1.1 number form, a bad tag, bytes
that are no UTF-8, a rally point the arm would never engage, ...), so every
case must be refused.  Nothing is deleted, so no mutation can undo another.

``python -m tests.fuzz_scenarios --seed S --count N --folder DIR`` writes them,
then runs ``simulate`` and ``analyze`` on each in a child forked from one
process that has imported the package (as the console script would, ~50 ms a
case instead of ~1 s), and prints one JSON report: for each case and command the
exit status, stderr, wall time and the child's peak memory above the parent's.
Each child runs ``recovery_drake.cli.main`` exactly as the console script does;
an exception escaping it is printed as Python would print it.
"""

import argparse
import json
import os
import random
import re
import resource
import signal
import sys
import time
import traceback
from pathlib import Path

PAPER = (Path(__file__).parents[1] / "recovery_drake" / "scenarios" / "paper.yaml").read_text()
# A "key: value" line of paper.yaml (value on the same line, no comment lines).
_LEAF = re.compile(r"^(?P<indent> *)(?P<key>\w+): (?P<value>\S.*)$")

_POSITIVE = {
    "duration_s",
    "mass_kg",
    "arm_length_m",
    "Ixx_kg_m2",
    "Iyy_kg_m2",
    "Izz_kg_m2",
    "capture_radius_m",
    "settle_tolerance_m",
    "log_period_s",
    "max_step_size",
    "accuracy",
}
_CHOICE_KEYS = {
    "elbow_branch",
    "horizontal_model",
    "joint_velocity_reference",
    "systems",
    "arm_motor_model",
    "model",
    "grade",
    "intensity",
}
_BOOL_KEYS = {"use_error_control", "publish_every_time_step"}
_WORDS = ["abc", "sideways", "NaN?", "1.2.3", "five", "~~", "yes please", "0x", "1e", "--1"]


def _leaves(lines):
    """(index, indent, key, value) of every one-line leaf of the document."""
    found = []
    for i, line in enumerate(lines):
        match = _LEAF.match(line)
        if match and not match["value"].startswith("#"):
            found.append((i, match["indent"], match["key"], match["value"]))
    return found


def _is_list(value):
    return value.startswith("[")


def _is_number(value):
    try:
        float(value)
    except ValueError:
        return False
    return True


# Each mutation takes (rng, lines) and returns (new lines, what it did); it must
# make the document invalid by itself.


def _wrong_type(rng, lines):
    i, indent, key, value = rng.choice([leaf for leaf in _leaves(lines) if leaf[2] != "rotation"])
    if key in _BOOL_KEYS:
        new = rng.choice(["'maybe'", "[true]", "{a: 1}", "2.5"])
    elif key == "integration_scheme" or key in _CHOICE_KEYS:
        new = rng.choice(["sideways", "[positive]", "{x: 1}", "3"])
    elif _is_list(value):
        new = rng.choice(["3", "'[1, 2, 3]'", "{x: 1}", "[a, b, c]", '[1, "2", 3]', "[[1], 2, 3]"])
    else:
        new = rng.choice([f"'{value}'", rng.choice(_WORDS), "[1.0]", "{v: 1}", "true", "null"])
    lines[i] = f"{indent}{key}: {new}"
    return lines, f"{key}: {new}"


def _out_of_domain(rng, lines):
    numeric = [
        leaf
        for leaf in _leaves(lines)
        if (_is_number(leaf[3]) or _is_list(leaf[3])) and leaf[2] not in _BOOL_KEYS
    ]
    i, indent, key, value = rng.choice(numeric)
    bad = [".nan", ".inf", "-.inf", "1.0e300", "-1.0e300", "9" * rng.randint(20, 900)]
    if key in _POSITIVE:
        bad += ["0", "-1.0", "1.0e-12"]
    if key in ("kp", "kd") or key.startswith("K_"):
        bad += ["-1.0"]
    new_item = rng.choice(bad)
    if _is_list(value):
        items = [item.strip() for item in value.strip("[]").split(",")]
        items[rng.randrange(len(items))] = new_item
        new = "[" + ", ".join(items) + "]"
    else:
        new = new_item
    lines[i] = f"{indent}{key}: {new}"
    return lines, f"{key}: {new[:40]}"


def _wrong_length(rng, lines):
    # An empty list (air.gusts) has any length: only fixed-length ones can be wrong.
    lists = [
        leaf
        for leaf in _leaves(lines)
        if _is_list(leaf[3]) and "deg" not in leaf[3] and leaf[3].strip() != "[]"
    ]
    i, indent, key, value = rng.choice(lists)
    items = [item.strip() for item in value.strip("[]").split(",")]
    items = items[: rng.randrange(len(items))] if rng.random() < 0.5 else items + ["0.0"]
    new = "[" + ", ".join(items) + "]"
    lines[i] = f"{indent}{key}: {new}"
    return lines, f"{key}: {new}"


def _unknown_key(rng, lines):
    i, indent, key, _ = rng.choice(_leaves(lines))
    typo = rng.choice([key + "s", key.upper(), key[:-1], "colour", "mass"])
    if typo == key:
        typo = key + "_typo"
    lines.insert(i + 1, f"{indent}{typo}: 1.0")
    return lines, f"unknown key {typo}"


def _repeated_key(rng, lines):
    i, indent, key, value = rng.choice(_leaves(lines))
    lines.insert(i + 1, f"{indent}{key}: {value}")
    return lines, f"{key} twice"


def _broken_yaml(rng, lines):
    i, indent, key, value = rng.choice(_leaves(lines))
    new = rng.choice(
        [
            f"{indent}{key}: [{value}",
            f"{indent}{key}: {value}]",
            f"{indent}{key}: {{{value}",
            f"{indent} {key}: {value}",
            f"\t{key}: {value}",
            f"{indent}{key}: {value}: 1",
            f"{indent}{key} {value}",
            f"{indent}{key}: '{value}",
        ]
    )
    lines[i] = new
    return lines, f"broken: {new.strip()[:40]}"


def _hostile(rng, lines):
    kind = rng.choice(["alias", "nesting", "long", "bomb"])
    if kind == "alias":
        lines = ["base: &b [1, 2, 3]", *lines, "rally_velocity_m_per_s: *b"]
        lines = [line for line in lines if not line.startswith("rally_velocity_m_per_s: [")]
    elif kind == "nesting":
        depth = rng.randint(33, 5000)
        lines.append("rally_velocity_m_per_s: " + "[" * depth + "]" * depth)
    elif kind == "long":
        lines.append("elbow_branch: " + "x" * rng.randint(1001, 200_000))
    else:
        lines = [
            "a: &a [1, 1, 1, 1, 1, 1, 1, 1, 1]",
            *(
                f"{n}: &{n} [{', '.join([f'*{p}'] * 9)}]"
                for p, n in zip("abcdefgh", "bcdefghi", strict=True)
            ),
        ]
    return lines, kind


def _yaml_1_1_number(rng, lines):
    i, indent, key, value = rng.choice(
        [leaf for leaf in _leaves(lines) if _is_number(leaf[3]) and leaf[2] not in _BOOL_KEYS]
    )
    new = rng.choice(["1:30", "017", "0b101", "1_000", "08", "2:05:00", "0.000_5"])
    lines[i] = f"{indent}{key}: {new}"
    return lines, f"{key}: {new}"


def _bad_tag(rng, lines):
    i = next(i for i, line in enumerate(lines) if line.strip().startswith("rotation:"))
    new = rng.choice(
        [
            "!Rpy { deg: [1, 2] }",
            "!Rpy { deg: [.inf, 0, 0] }",
            "!Rpy { rad: [0, 0, 0], deg: [0, 0, 0] }",
            "!AngleAxis { angle_deg: 90, axis: [0, 0, 0] }",
            "!AngleAxis { angle_deg: .nan, axis: [0, 0, 1] }",
            "!Unknown { deg: [0, 0, 0] }",
            "!Uniform {}",
            "!Rpy [0, 0, 0]",
            "!Rpy { deg: [0, 0, 0], extra: 1 }",
        ]
    )
    lines[i] = f"  rotation: {new}"
    return lines, f"rotation: {new}"


def _not_a_scenario(rng, lines):
    text = rng.choice(
        ["", "# only a comment", "- 1\n- 2", "42", "'text'", "null", "---\n---", "[]", "{}: 1"]
    )
    return text.split("\n"), f"document {text!r}"


def _physics(rng, lines):
    text = "\n".join(lines)
    edits = [
        ("rally_point_m: [0.5, 0.5, 0.5]", "rally_point_m: [0.0, 0.0, 1.5]"),  # on the edge
        ("rally_point_m: [0.5, 0.5, 0.5]", "rally_point_m: [3.0, 0.0, 0.5]"),  # out of reach
        ("Izz_kg_m2: 0.088", "Izz_kg_m2: 0.2"),  # no rigid body
        ("min_cos_tilt: 0.1", "min_cos_tilt: 1.5"),
        ("log_period_s: 0.01", "log_period_s: 20.0"),  # longer than the run
        ("log_period_s: 0.01", "log_period_s: 1.0e-5"),  # 1.5e6 samples
        ("integration_scheme: runge_kutta3", "integration_scheme: cenic"),
        ("integration_scheme: runge_kutta3", "integration_scheme: euler_forward"),
        ("target_realtime_rate: 0.0", "target_realtime_rate: -1.0"),
        ("max_step_size: 0.01", "max_step_size: 1.0e-9"),
        ("translation: [0.0, 0.0, 0.0]", "translation: [0.0, 0.0, 0.0]\n  base_frame: world"),
        ("use_error_control: true", "use_error_control: true\n  start_time: 1.0"),
    ]
    old, new = rng.choice(edits)
    return text.replace(old, new, 1).split("\n"), new.strip()


MUTATIONS = (
    _wrong_type,
    _out_of_domain,
    _wrong_length,
    _unknown_key,
    _repeated_key,
    _broken_yaml,
    _hostile,
    _yaml_1_1_number,
    _bad_tag,
    _not_a_scenario,
    _physics,
)
# Mutations that replace the whole document: applied alone.
_WHOLE = (_hostile, _not_a_scenario)


def malformed_scenarios(seed: int, count: int) -> list:
    """``count`` (name, bytes, what) of malformed scenario files, the same for a seed."""
    rng = random.Random(seed)
    cases = []
    for index in range(count):
        mutation = MUTATIONS[index % len(MUTATIONS)]  # every kind, evenly
        lines, what = mutation(rng, PAPER.splitlines())
        done = [what]
        if mutation not in _WHOLE and rng.random() < 0.3:
            second = rng.choice([m for m in MUTATIONS if m not in _WHOLE])
            lines, what = second(rng, lines)
            done.append(what)
        data = ("\n".join(lines) + "\n").encode()
        if rng.random() < 0.05:  # bytes that are no UTF-8, or a NUL
            position = rng.randrange(len(data) + 1)
            data = data[:position] + rng.choice([b"\xff\xfe", b"\x00", b"\xc3("]) + data[position:]
            done.append("invalid bytes")
        cases.append((f"case{index:04d}.yaml", data, "; ".join(done)))
    return cases


# ---- the driver ---------------------------------------------------------------

# A case that takes longer than this is killed and reported (s).
CASE_TIMEOUT_S = 30


def _run_case(argv, stderr_path) -> dict:
    """Runs main(argv) in a forked child; its status, stderr, time and peak memory."""
    parent_rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    start = time.monotonic()
    pid = os.fork()
    if pid == 0:  # the child: the console script's main, stderr to a file
        status = 1
        try:
            with open(stderr_path, "w") as stderr, open(os.devnull, "w") as stdout:
                os.dup2(stderr.fileno(), 2)
                os.dup2(stdout.fileno(), 1)
                signal.alarm(CASE_TIMEOUT_S)
                from recovery_drake.cli import main

                try:
                    status = main(argv)
                except SystemExit as exit_:
                    status = exit_.code if isinstance(exit_.code, int) else 1
                except BaseException:
                    traceback.print_exc()
                    status = 1
                sys.stdout.flush()
                sys.stderr.flush()
        finally:
            os._exit(status)
    _, wait_status, usage = os.wait4(pid, 0)
    seconds = time.monotonic() - start
    code = os.waitstatus_to_exitcode(wait_status)
    return {
        "code": code,
        "stderr": Path(stderr_path).read_text(errors="replace"),
        "seconds": seconds,
        # ru_maxrss is in KiB on Linux; the child starts as a copy of the parent.
        "peak_mb_above_parent": max(0, usage.ru_maxrss - parent_rss) / 1024,
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=8)
    parser.add_argument("--count", type=int, default=300)
    parser.add_argument("--folder", type=Path, required=True)
    args = parser.parse_args(argv)
    # Imported before forking, as the console script has them by the time it
    # reads a scenario.
    import recovery_drake.analysis.analyze  # noqa: F401
    import recovery_drake.cli  # noqa: F401
    import recovery_drake.report.analysis_files  # noqa: F401
    import recovery_drake.report.files  # noqa: F401
    import recovery_drake.systems.simulation  # noqa: F401

    args.folder.mkdir(parents=True, exist_ok=True)
    report = []
    for name, data, what in malformed_scenarios(args.seed, args.count):
        path = args.folder / name
        path.write_bytes(data)
        for command in ("simulate", "analyze"):
            out = args.folder / f"out-{command}-{name}"
            result = _run_case(
                [command, "--scenario", str(path), "--output", str(out)],
                args.folder / f"{name}.{command}.stderr",
            )
            result.update(case=name, command=command, what=what, output_exists=out.exists())
            report.append(result)
    json.dump(report, sys.stdout)
    return 0


if __name__ == "__main__":
    sys.exit(main())
