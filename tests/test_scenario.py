"""LoadScenario, one source of the paper's numbers, validation in Python, pickling."""

import dataclasses
import pickle
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pytest
from pydrake.common.schema import Transform

from recovery_drake import LoadScenario, Scenario, ScenarioError, run_scenario, scenario_to_yaml
from recovery_drake.scenario import paper_scenario_path, shipped_scenario_names
from recovery_drake.scenario.sweep_spec import LoadSweepSpec


def test_paper_yaml_equals_the_dataclass_defaults():
    """The paper's numbers are written twice (defaults, paper.yaml): held equal."""
    paper, defaults = LoadScenario(scenario_name="paper"), Scenario()
    # The mount's rotation is spelt as Rpy in the file and as a matrix by default.
    assert paper.arm_mount.GetDeterministicValue().IsExactlyEqualTo(
        defaults.arm_mount.GetDeterministicValue()
    )
    same_mount = Transform()
    assert scenario_to_yaml(dataclasses.replace(paper, arm_mount=same_mount)) == scenario_to_yaml(
        dataclasses.replace(defaults, arm_mount=same_mount)
    )


def test_paper_yaml_sets_every_field():
    """paper.yaml spells out every top-level field, so it documents the run alone."""
    text = paper_scenario_path().read_text()
    for field in dataclasses.fields(Scenario):
        assert f"\n{field.name}:" in "\n" + text, field.name


def test_paper_is_a_named_shipped_scenario():
    assert "paper" in shipped_scenario_names()
    with pytest.raises(ScenarioError, match="scenario_name must be one of"):
        LoadScenario(scenario_name="no_such_scenario")


def test_layers_override_in_order(tmp_path):
    path = tmp_path / "short.yaml"
    path.write_text("duration_s: 3.0\ncapture_radius_m: 0.1\n")
    scenario = LoadScenario(scenario_name="paper", filename=path, data="duration_s: 2.0")
    assert scenario.duration_s == 2.0  # data over file
    assert scenario.capture_radius_m == 0.1  # file over the shipped scenario
    assert scenario.rally_point_m == [0.5, 0.5, 0.5]  # left to the paper


def test_defaults_are_a_layer_and_are_not_modified():
    base = LoadScenario(data="duration_s: 4.0")
    scenario = LoadScenario(defaults=base, data="log_period_s: 0.02")
    assert (scenario.duration_s, scenario.log_period_s) == (4.0, 0.02)
    assert base.log_period_s == 0.01


def test_inline_data_errors_name_the_field():
    with pytest.raises(ScenarioError, match=r"scenario data: .*capture_radius_m must be positive"):
        LoadScenario(data="capture_radius_m: -1")
    with pytest.raises(ScenarioError, match=r"scenario data: rally_point_m\[1\] must be a number"):
        LoadScenario(data="rally_point_m: [0.5, x, 0.5]")


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda s: setattr(s, "capture_radius_m", -1.0), "capture_radius_m must be positive"),
        (lambda s: setattr(s, "capture_radius_m", "5 cm"), "capture_radius_m must be a number"),
        (lambda s: setattr(s.quadrotor, "mass_kg", 0.0), "quadrotor.mass_kg must be positive"),
        (lambda s: setattr(s, "rally_point_m", [0.5, 0.5]), "rally_point_m must have 3 numbers"),
        (lambda s: setattr(s, "elbow_branch", "up"), "elbow_branch must be one of"),
        (lambda s: setattr(s, "quadrotor", None), "quadrotor must be of type QuadrotorParameters"),
        (lambda s: setattr(s, "rally_point_m", [9.0, 0.0, 0.5]), "out of the arm's reach"),
    ],
)
def test_a_scenario_edited_in_python_is_validated_before_it_runs(edit, message):
    scenario = LoadScenario(scenario_name="paper")
    edit(scenario)
    with pytest.raises(ScenarioError, match=message):
        run_scenario(scenario, duration_s=0.1)


def test_a_scenario_pickles_exactly():
    scenario = LoadScenario(
        scenario_name="paper", data="duration_s: 0.1\nwind_force_N: [0.1, 0, 0]"
    )
    scenario.rally_point_m = [0.5, 0.4999999999999999, 0.5]  # not a round number
    copy = pickle.loads(pickle.dumps(scenario))
    assert isinstance(copy, Scenario)
    assert scenario_to_yaml(copy) == scenario_to_yaml(scenario)
    assert copy.rally_point_m == scenario.rally_point_m
    assert copy.arm_mount.GetDeterministicValue().IsExactlyEqualTo(
        scenario.arm_mount.GetDeterministicValue()
    )


def test_a_deep_copy_is_equal_and_shares_nothing():
    import copy as copying

    scenario = LoadScenario(scenario_name="realistic")
    scenario.arm_mount.translation = [0.1, 0.2, 0.3]
    copy = copying.deepcopy(scenario)
    assert scenario_to_yaml(copy) == scenario_to_yaml(scenario)
    copy.quadrotor_initial_state.position_m[0] = 9.0
    copy.air.gusts[0].amplitude_m_per_s = 9.0
    copy.arm_mount.translation = [9.0, 9.0, 9.0]
    copy.simulator_config.accuracy = 0.5
    assert scenario.quadrotor_initial_state.position_m[0] == 2.657
    assert scenario.air.gusts[0].amplitude_m_per_s == 1.5
    assert list(scenario.arm_mount.translation) == [0.1, 0.2, 0.3]
    assert scenario.simulator_config.accuracy == 1e-5


def _final_position(scenario: Scenario) -> list:
    return list(run_scenario(scenario).quadrotor_state[-1, 6:9])


def test_scenarios_run_in_a_process_pool_as_in_process():
    scenarios = [
        LoadScenario(scenario_name="paper", data=f"duration_s: 0.5\nwind_force_N: [{f}, 0, 0]")
        for f in (0.0, 1.0)
    ]
    with ProcessPoolExecutor(max_workers=2) as pool:
        remote = list(pool.map(_final_position, scenarios))
    local = [_final_position(s) for s in scenarios]
    assert remote == local  # bit for bit
    assert remote[0] != remote[1]


# Found by a hostile review: each edit must give one ScenarioError naming the field.
@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda s: setattr(s, "rally_point_m", np.array([0.5, 0.5, np.nan])), "finite"),
        (lambda s: setattr(s, "wind_force_N", np.array([np.inf, 0, 0])), "wind_force_N"),
        (lambda s: setattr(s, "rally_point_m", [np.float32("nan"), 0.5, 0.5]), "finite"),
        (lambda s: setattr(s, "duration_s", np.float32(1e30)), "beyond"),
        (lambda s: setattr(s.quadrotor, "mass_kg", np.int64(10**12)), "beyond"),
        (lambda s: setattr(s.simulator_config, "start_time", 5.0), "start_time must be 0"),
        (lambda s: setattr(s.simulator_config, "start_time", -3.0), "start_time must be 0"),
        (lambda s: setattr(s.simulator_config, "max_step_size", np.inf), "max_step_size"),
        (lambda s: setattr(s.simulator_config, "accuracy", 1e300), "accuracy"),
        (lambda s: setattr(s.simulator_config, "target_realtime_rate", 1e-12), "realtime"),
        (lambda s: setattr(s.simulator_config, "target_realtime_rate", -1.0), "realtime"),
        (lambda s: setattr(s.simulator_config, "integration_scheme", "cenic"), "scheme"),
    ],
)
def test_numbers_anywhere_in_a_scenario_are_bounded(edit, message):
    scenario = LoadScenario(scenario_name="paper", data="duration_s: 0.05")
    edit(scenario)
    with pytest.raises(ScenarioError, match=message):
        run_scenario(scenario)


@pytest.mark.parametrize(
    "mount, message",
    [
        (
            "{rotation: !AngleAxis {angle_deg: 10, axis: [0, 0, 0]}}",
            "axis must be a vector of length",
        ),
        ("{rotation: !Rpy {deg: [.inf, 0, 0]}}", "finite"),
        ("{rotation: !AngleAxis {angle_deg: .nan, axis: [0, 0, 1]}}", "finite"),
        ("{translation: [1.0e300, 0, 0]}", "arm_mount.translation"),
    ],
)
def test_a_bad_arm_mount_is_named(mount, message):
    with pytest.raises(ScenarioError, match=message):
        LoadScenario(data=f"arm_mount: {mount}")


def test_the_error_names_the_layer_that_brought_the_bad_value(tmp_path):
    path = tmp_path / "heavy.yaml"
    path.write_text("quadrotor: {mass_kg: -1.0}\n")
    with pytest.raises(ScenarioError, match=f"^{path}: quadrotor.mass_kg must be positive"):
        LoadScenario(scenario_name="paper", filename=path, data="duration_s: 1.0")


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"data": 5}, "data must be YAML text"),
        ({"filename": 5}, "filename must be a path"),
        ({"filename": "."}, "is a folder"),
    ],
)
def test_load_scenario_arguments_of_the_wrong_kind(kwargs, message):
    with pytest.raises(ScenarioError, match=message):
        LoadScenario(**kwargs)


def test_invalid_defaults_are_named():
    defaults = Scenario()
    defaults.duration_s = "abc"
    with pytest.raises(ScenarioError, match="defaults: duration_s must be a number"):
        LoadScenario(defaults=defaults, data="log_period_s: 0.02")
    with pytest.raises(ScenarioError, match="duration_s must be a number"):
        pickle.dumps(defaults)


def test_scenarios_compare_by_value():
    assert Scenario() == Scenario()
    assert LoadScenario(scenario_name="paper") == Scenario()
    assert LoadScenario(data="duration_s: 3.0") != Scenario()


@pytest.mark.parametrize(
    "data, message",
    [
        ('duration_s: "2"', "duration_s must be a number, got '2'"),
        ("wind_force_N: ['1', 0, 0]", r"wind_force_N\[0\] must be a number"),
        ("quadrotor: {mass_kg: 1.0}\nquadrotor: {Ixx_kg_m2: 0.1}", "'quadrotor' is given twice"),
        ("quadrotor: {mass_kg: 1.0, mass_kg: 2.0}", "'mass_kg' is given twice"),
        ("log_period_s: 1.0e-9", "at least 1e-06 s"),
        ("simulator_config: {max_step_size: 1.0e-9}", "at least 1e-06 s"),
        ("simulator_config: {max_step_size: 1.0e-6}", "max_step_size must be at least 0.0001 s"),
        (
            "simulator_config: {target_realtime_rate: 1.0e-9}",
            "target_realtime_rate 1e-09 paces the 15 s run to 1.5e\\+10 s",
        ),
        (
            "sensing: {model: estimated, inertial: {rate_hz: 10000.0, latency_s: 0.0}}",
            r"sensing\.inertial\.rate_hz must be in \[0\.1, 1000\] Hz",
        ),
        (
            "air: {rotor_drag_per_s: [0.3, 0.3, 0.1], turbulence: {intensity: light, "
            "noise_sample_period_s: 1.0e-6}}",
            r"noise_sample_period_s must be in \[0\.001, 1\] s",
        ),
        ("duration_s: 1.0e5\nlog_period_s: 1.0e-3", "more than the 1e\\+06"),
        (
            "arm_mount: {translation: !UniformVector {min: [0, 0, 0], max: [1, 1, 1]}}",
            "arm_mount must be a fixed pose",
        ),
        ("1: 2", "keys must be field names"),
    ],
)
def test_yaml_that_would_hide_a_mistake_is_refused(data, message):
    with pytest.raises(ScenarioError, match=message):
        LoadScenario(data=data)


def test_yaml_1_2_numbers_are_numbers():
    scenario = LoadScenario(data="duration_s: 1e1\nsimulator_config: {accuracy: 1e-6}")
    assert (scenario.duration_s, scenario.simulator_config.accuracy) == (10.0, 1e-6)


def test_a_special_file_is_not_a_scenario():
    with pytest.raises(ScenarioError, match="is not a regular file"):
        LoadScenario(filename="/dev/null")


_ALIAS_BOMB = "".join(
    f"{name}: &{name} [{', '.join([f'*{previous}'] * 9)}]\n"
    for previous, name in zip("abcdefgh", "bcdefghi", strict=True)
)


@pytest.mark.parametrize(
    "data, message",
    [
        ("a: &a [1, 1, 1, 1, 1, 1, 1, 1, 1]\n" + _ALIAS_BOMB, "anchors and aliases are not"),
        ("rally_point_m: " + "[" * 3000 + "]" * 3000, "nested more than 32 levels deep"),
        ("duration_s: " + "9" * 5000, "a value of 5000 characters"),
        ("duration_s: " + "9" * 400, r"duration_s = 9{60}\.\.\. \(400 characters\) is beyond"),
        ("elbow_branch: " + "x" * 100_000, "a value of 100000 characters"),
        ("x: 1\n" * 300_000, "more than the 1000000 a scenario needs"),
    ],
)
def test_a_hostile_document_is_refused_quickly_in_one_short_line(data, message):
    """An alias bomb once cost 8.2 GB and a 522 MB message; now a line, at once."""
    with pytest.raises(ScenarioError, match=message) as raised:
        LoadScenario(data=data)
    assert len(str(raised.value)) < 200 and "\n" not in str(raised.value)


# ---- issue 8, remaining classes ------------------------------------------------


@pytest.mark.parametrize(
    "number, yaml_1_1",
    [
        ("1:30", "90"),  # sexagesimal integer
        ("-1:30", "-90"),
        ("1:30.5", "90.5"),  # sexagesimal float
        ("017", "15"),  # leading zero: octal in YAML 1.1
        ("08", "a string"),  # leading zero that is no octal
        ("0b11", "3"),  # binary
        ("1_000", "1000"),  # digit separators
        ("0.000_1", "0.0001"),
    ],
)
@pytest.mark.parametrize(
    "template, field",
    [
        ("quadrotor: {{mass_kg: {}}}", "quadrotor.mass_kg"),
        ("rally_point_m: [0.5, {}, 0.5]", r"rally_point_m\[1\]"),
        ("simulator_config: {{max_step_size: {}}}", "simulator_config.max_step_size"),
        ("arm_mount: {{translation: [{}, 0, 0]}}", r"arm_mount.translation\[0\]"),
    ],
)
def test_a_number_yaml_1_1_reads_differently_is_refused_naming_the_field(
    number, yaml_1_1, template, field
):
    """``mass_kg: 1:30`` was a 90 kg quadrotor and ``017`` one of 15 kg, silently."""
    with pytest.raises(ScenarioError, match=f"{field} = '{number}' is a YAML 1.1 form") as e:
        LoadScenario(data=template.format(number))
    assert f"reads as {yaml_1_1}:" in str(e.value)


@pytest.mark.parametrize("number", ["0", "0.5", "-0.25", "+1.5", "1e-5", ".5", "5.", "10"])
def test_plain_decimal_numbers_still_load(number):
    scenario = LoadScenario(data=f"wind_force_N: [{number}, 0, 0]")
    assert scenario.wind_force_N[0] == float(number)


@pytest.mark.parametrize(
    "moments, field",
    [
        ((1e-5, 0.044, 0.088), "Izz_kg_m2"),  # the hostile review's hanging run
        ((0.2, 0.044, 0.088), "Ixx_kg_m2"),
        ((0.044, 0.2, 0.088), "Iyy_kg_m2"),
    ],
)
def test_moments_of_inertia_no_rigid_body_has_are_refused(moments, field):
    scenario = LoadScenario(scenario_name="paper", data="duration_s: 0.05")
    q = scenario.quadrotor
    q.Ixx_kg_m2, q.Iyy_kg_m2, q.Izz_kg_m2 = moments
    with pytest.raises(ScenarioError, match=f"quadrotor.{field} = .* more than the sum"):
        run_scenario(scenario)


def test_the_paper_flat_plate_inertia_is_the_accepted_limit():
    scenario = LoadScenario(scenario_name="paper")
    q = scenario.quadrotor
    assert q.Ixx_kg_m2 + q.Iyy_kg_m2 == pytest.approx(q.Izz_kg_m2)  # exactly on the limit
    LoadScenario(data="quadrotor: {Ixx_kg_m2: 0.03, Iyy_kg_m2: 0.05, Izz_kg_m2: 0.08}")


@pytest.mark.parametrize("base_frame", ["world", "carrier", ""])
def test_a_base_frame_is_refused_rather_than_ignored(base_frame):
    with pytest.raises(ScenarioError, match="arm_mount.base_frame is not used"):
        LoadScenario(data=f"arm_mount: {{base_frame: '{base_frame}', translation: [0, 0, 0]}}")


@pytest.mark.parametrize(
    "rally_point, message",
    [
        ([0.0, 0.0, 1.5], "on the edge of the arm's 1.000 m reach"),  # exactly on it
        ([0.0, 0.0, 1.46], "on the edge"),  # within the capture radius of it
        ([0.0, 0.0, 1.51], "out of the arm's reach"),
    ],
)
def test_a_rally_point_the_arm_would_never_engage_is_refused(rally_point, message):
    """[0, 0, 1.5] was accepted, and the arm never moved: the tip ended 1.414 m away."""
    with pytest.raises(ScenarioError, match=message):
        LoadScenario(data=f"rally_point_m: {rally_point}")


def test_a_rally_point_just_inside_the_edge_is_entered_and_caught():
    """The validation's edge and the planner's witness agree: inside by the capture
    radius, the quadrotor enters the reach and is caught."""
    scenario = LoadScenario(scenario_name="paper", data="rally_point_m: [0.0, 0.0, 1.449]")
    run = run_scenario(scenario)
    assert run.scope_entry_time_s is not None and run.capture_time_s is not None
    assert run.capture_time_s < scenario.duration_s


@pytest.mark.parametrize("argument", ["paper", b"paper", Path("paper.yaml")])
def test_a_name_where_a_scenario_belongs_says_how_to_load_it(argument):
    from recovery_drake import MakeRecoveryDiagram

    for call in (run_scenario, MakeRecoveryDiagram):
        with pytest.raises(ScenarioError, match="expected a Scenario, got .*LoadScenario"):
            call(argument)


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda s: setattr(s, "duration_s", "abc"), "duration_s must be a number, got 'abc'"),
        (lambda s: setattr(s, "rally_point_m", None), "rally_point_m must be a list, got None"),
        (lambda s: setattr(s.quadrotor, "mass_kg", True), "mass_kg must be a number, got True"),
        (lambda s: setattr(s.quadrotor, "mass_kg", 0), "mass_kg must be positive"),
    ],
)
def test_python_values_of_the_wrong_kind_are_named(edit, message):
    scenario = Scenario()
    edit(scenario)
    with pytest.raises(ScenarioError, match=message):
        run_scenario(scenario)


# ---- found by the hostile review of issue 8 --------------------------------------


@pytest.mark.parametrize(
    "data, message",
    [
        ("duration_s: !!int 017", "explicit YAML type tags"),
        ("duration_s: !!float 1:30", "explicit YAML type tags"),
        ("arm_mount: {rotation: !Rpy {deg: [!!int 010, 0, 0]}}", "explicit YAML type tags"),
        ("duration_s: !!python/object/apply:os.system ['true']", "explicit YAML type tags"),
        ("duration_s: 0x1_0", "duration_s = '0x1_0' is a YAML 1.1 form"),
        ("duration_s: 0b_", "duration_s = '0b_' is a YAML 1.1 form"),
        ("simulator_config: {use_error_control: off}", "use_error_control = 'off' is a YAML"),
        ("simulator_config: {use_error_control: Yes}", "use_error_control = 'Yes' is a YAML"),
        ("quadrotor: {foo: 1}", "quadrotor.foo is not a field of quadrotor; its fields are"),
        ("simulator_config: {foo: 1}", "simulator_config.foo is not a field of simulator_config"),
        ("arm_mount: {translation: [0, 0, 0], foo: 2}", "arm_mount.foo is not a field"),
        ("rally_pont_m: [0, 0, 0]", "rally_pont_m is not a scenario field; did you mean rally_po"),
        ("quadrotor: !Foo {mass_kg: 2}", "quadrotor takes no tag, got !Foo"),
        ("arm_mount: !Rpy {translation: [0, 0, 0]}", "arm_mount takes no tag, got !Rpy"),
        (
            "arm_mount: {rotation: !Rpy {deg: [3.6e9, 0, 0]}}",
            r"rotation.deg\[0\] = 3600000000.0 is",
        ),
        ("arm_mount: {rotation: !AngleAxis {angle_deg: 3.6e9, axis: [0, 0, 1]}}", "angle_deg = "),
        ("arm_mount: {rotation: !AngleAxis {angle_deg: 3, axis: [1e300, 0, 0]}}", r"axis\[0\]"),
        ("arm_mount: {rotation: !AngleAxis {angle_deg: 3, axis: [1e-200, 0, 0]}}", "length at"),
        ("arm_mount: {rotation: !Rpy {deg: [1, 2]}}", "rotation.deg must be 3 numbers"),
        ("arm_mount: {rotation: !Rpy {deg: [.inf, 0, 0]}}", "rotation.deg must hold finite"),
        ("arm_mount: {rotation: !Unknown {deg: [0, 0, 0]}}", "rotation must be !Rpy"),
        ("arm_mount: {translation: 3}", "arm_mount.translation must be a list of 3 numbers"),
        ("arm_mount: {translation: [0, 0]}", "arm_mount.translation must be a list of 3 numbers"),
        ("simulator_config: {use_error_control: 1}", "use_error_control must be true or false"),
        ("simulator_config: {max_step_size: abc}", "max_step_size must be a number, got 'abc'"),
        ("{}: 1", "keys must be field names"),
        ("!Foo {duration_s: 5.0}", "a scenario takes no tag, got !Foo"),
        ("horizontal_model: !Foo as_printed", "horizontal_model takes no tag, got !Foo"),
        ("rally_point_m: [!Foo 0.5, 0.5, 0.5]", r"rally_point_m\[0\] takes no tag, got !Foo"),
        ("duration_s: +0x10", "duration_s = '\\+0x10' is a YAML 1.1 form"),
    ],
)
def test_what_the_review_found_is_refused_naming_the_field(data, message):
    with pytest.raises(ScenarioError, match=message) as raised:
        LoadScenario(data=data)
    assert "\n" not in str(raised.value)


def test_a_small_nonzero_axis_is_a_rotation():
    scenario = LoadScenario(
        data="arm_mount: {rotation: !AngleAxis {angle_deg: 30, axis: [1.0e-3, 0, 0]}}"
    )
    R = scenario.arm_mount.GetDeterministicValue().rotation().matrix()
    np.testing.assert_allclose(R[0], [1, 0, 0], atol=1e-12)


@pytest.mark.parametrize(
    "field, value",
    [
        ("rally_point_m", np.array([0.5, 0.5, 0.5])),
        ("rally_point_m", (0.5, 0.5, 0.5)),
        ("wind_force_N", np.zeros(3, dtype=np.float32)),
    ],
)
def test_numpy_arrays_and_tuples_are_the_same_values_as_lists(field, value):
    """An array gave a ValueError from scenario comparison, a tuple "differs from the
    one the diagram was built from"."""
    scenario = Scenario(duration_s=0.2)
    setattr(scenario, field, value)
    assert scenario == Scenario(duration_s=0.2)
    as_list = run_scenario(Scenario(duration_s=0.2))
    run = run_scenario(scenario)
    np.testing.assert_array_equal(run.quadrotor_state, as_list.quadrotor_state)


def test_a_drake_transform_object_as_mount_is_one_line():
    from pydrake.math import RigidTransform

    scenario = Scenario()
    scenario.arm_mount = RigidTransform()
    with pytest.raises(ScenarioError, match="arm_mount must be a Transform") as raised:
        run_scenario(scenario)
    assert "\n" not in str(raised.value)


def test_a_huge_file_is_refused_without_reading_it(tmp_path):
    import resource
    import time

    path = tmp_path / "huge.yaml"
    with path.open("wb") as file:  # sparse: 1.5 GB that take no disk
        file.truncate(1_500_000_000)
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    start = time.monotonic()
    with pytest.raises(ScenarioError, match="larger than the 4000000 bytes"):
        LoadScenario(filename=path)
    assert time.monotonic() - start < 2
    grown_mb = (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before) / 1024
    assert grown_mb < 50


def test_a_field_a_scenario_does_not_have_cannot_be_set():
    scenario = LoadScenario(scenario_name="realistic")
    with pytest.raises(AttributeError, match="Scenario has no field 'rally_point'.*rally_point_m"):
        scenario.rally_point = [1.0, 2.0, 3.0]
    with pytest.raises(AttributeError, match="GraspParameters has no field 'stiffness'"):
        scenario.grasp.stiffness = 10.0
    scenario.rally_point_m = [0.7, 0.4, 0.5]  # a field is set as before
    moved = LoadScenario(scenario_name="realistic", data="rally_point_m: [0.7, 0.4, 0.5]")
    assert moved == scenario
    spec = LoadSweepSpec(filename="paper_start_box")
    with pytest.raises(AttributeError, match="SweepSpec has no field 'sample'"):
        spec.sample = 3


@pytest.mark.parametrize(
    "data, field, switch",
    [
        ("grasp: {stiffness_N_per_m: 10}", "grasp.stiffness_N_per_m", "grasp.model none"),
        ("sensing: {vision: {sigma_m: 0.01}}", "sensing.vision.sigma_m", "sensing.model exact"),
        (
            "integral_controller: {anti_windup_band_m: 0.3}",
            "integral_controller.anti_windup_band_m",
            "quadrotor_controller cascade",
        ),
        (
            "predictive_planner: {planning_period_s: 0.1}",
            "predictive_planner.planning_period_s",
            "arm_planner paper",
        ),
        (
            "air: {turbulence: {altitude_m: -100000}}",
            "air.turbulence.altitude_m",
            "air.turbulence.intensity none",
        ),
    ],
)
def test_a_setting_its_model_leaves_unused_is_refused_in_one_line(data, field, switch):
    with pytest.raises(ScenarioError, match=f"{field} has no effect with {switch}") as refused:
        LoadScenario(scenario_name="paper", data=data)
    assert "\n" not in str(refused.value)
    # Switched on, the same setting is taken.
    on = {
        "grasp.model none": "grasp: {model: spring_damper, stiffness_N_per_m: 500}",
        "sensing.model exact": "sensing: {model: estimated, vision: {sigma_m: 0.01}}",
    }
    if switch in on:
        LoadScenario(scenario_name="paper", data=on[switch])
