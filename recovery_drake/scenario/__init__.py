"""Scenarios: typed dataclasses loaded from YAML with pydrake.common.yaml.

The paper's section 4 ships as ``recovery_drake/scenarios/paper.yaml``; every
default below is also the paper's value, so ``Scenario()`` is the paper
scenario (tests/test_scenario.py holds the two equal).  ``LoadScenario``
rejects unknown keys (Drake's yaml_load_typed does that) and then
``validate_scenario`` checks every number, so a bad file is reported as one
``ScenarioError`` naming the file and the field.  A Scenario built or edited in
Python is validated by every function that runs it, with the same messages.

A Scenario pickles (through its YAML form, since Drake's ``Transform`` and
``SimulatorConfig`` do not), so process pools and Dask can ship it.
"""

from recovery_drake.scenario.loading import (
    PAPER_SCENARIO,
    LoadScenario,
    paper_scenario_path,
    scenario_from_argument,
    scenarios_directory,
    shipped_scenario_names,
    shipped_scenario_path,
)
from recovery_drake.scenario.schema import (
    ARM_MOTOR_MODELS,
    ARM_PLANNERS,
    GRASP_MODELS,
    QUADROTOR_CONTROLLERS,
    ROTOR_MODELS,
    SATELLITE_GRADES,
    SENSING_MODELS,
    SYSTEMS_BACKENDS,
    TURBULENCE_INTENSITIES,
    AirParameters,
    ArmGains,
    CarrierManoeuvre,
    CascadeGains,
    GraspParameters,
    Gust,
    IntegralControllerDesign,
    PredictivePlannerParameters,
    QuadrotorInitialState,
    QuadrotorParameters,
    RotorParameters,
    SatelliteSensor,
    Scenario,
    ScenarioError,
    SensingParameters,
    Turbulence,
    VisionSensor,
    scenario_differences,
    scenario_to_yaml,
)
from recovery_drake.scenario.validation import (
    MAX_LOG_SAMPLES,
    MAX_MAGNITUDE,
    MIN_POSITIVE,
    accepted_integration_schemes,
    check_timed_inputs,
    validate_scenario,
)

__all__ = [
    "MAX_LOG_SAMPLES",
    "MAX_MAGNITUDE",
    "MIN_POSITIVE",
    "PAPER_SCENARIO",
    "ARM_MOTOR_MODELS",
    "ARM_PLANNERS",
    "QUADROTOR_CONTROLLERS",
    "IntegralControllerDesign",
    "PredictivePlannerParameters",
    "GRASP_MODELS",
    "GraspParameters",
    "ROTOR_MODELS",
    "SATELLITE_GRADES",
    "SENSING_MODELS",
    "SYSTEMS_BACKENDS",
    "TURBULENCE_INTENSITIES",
    "AirParameters",
    "ArmGains",
    "CarrierManoeuvre",
    "CascadeGains",
    "Gust",
    "LoadScenario",
    "QuadrotorInitialState",
    "QuadrotorParameters",
    "RotorParameters",
    "SatelliteSensor",
    "Scenario",
    "ScenarioError",
    "SensingParameters",
    "Turbulence",
    "VisionSensor",
    "accepted_integration_schemes",
    "check_timed_inputs",
    "paper_scenario_path",
    "scenario_differences",
    "scenario_from_argument",
    "scenario_to_yaml",
    "scenarios_directory",
    "shipped_scenario_names",
    "shipped_scenario_path",
    "validate_scenario",
]
