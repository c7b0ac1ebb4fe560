"""Specs are values: read-only arrays, equality by content, equal hashes, pickling; results
compare arrays exactly."""

from __future__ import annotations

import dataclasses
import pickle

import numpy as np
import pytest

from dlcc.dynamics.robot import load_robot
from dlcc.records import FrozenDict, json_float
from dlcc.simulation.scenario import load_scenario


def test_scenario_arrays_cannot_be_changed_in_place():
    scenario = load_scenario("paper-ptp")
    for array in (scenario.controller.kp, scenario.controller.kd,
                  scenario.trajectory.goal.position):
        with pytest.raises(ValueError, match="read-only"):
            array[0] = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        scenario.payload_kg = 3.0  # type: ignore[misc]
    with pytest.raises(TypeError, match="immutable"):
        load_scenario("paper-ptp", {"payload_kg": 0.5}).overrides["payload_kg"] = 1.0


def test_a_spec_keeps_its_own_copy_of_the_arrays_it_was_given():
    scenario = load_scenario("paper-ptp")
    kp = np.full(6, 100.0)
    changed = scenario.with_gains(kp, np.full(6, 20.0))
    kp[0] = -5.0
    assert changed.controller.kp[0] == 100.0


def test_equal_specs_are_equal_and_hash_equal():
    a, b = load_scenario("paper-ptp"), load_scenario("paper-ptp")
    assert a == b and hash(a) == hash(b) and len({a, b}) == 1
    assert a != a.with_payload(0.5) and hash(a) != hash(a.with_payload(0.5))
    assert a != a.with_gains(a.controller.kp * 2, a.controller.kd)
    assert pickle.loads(pickle.dumps(a)) == a
    robot = load_robot("seed6r").description
    assert robot == load_robot("seed6r").description
    assert hash(robot) == hash(load_robot("seed6r").description)
    with pytest.raises(ValueError, match="read-only"):
        robot.links[0].com[0] = 1.0


def test_frozen_dict_pickles_and_refuses_changes():
    mapping = FrozenDict({"a": 1, "b": [1, 2]})
    assert pickle.loads(pickle.dumps(mapping)) == {"a": 1, "b": [1, 2]}
    for change in (lambda m: m.update(a=2), lambda m: m.pop("a"), lambda m: m.clear()):
        with pytest.raises(TypeError):
            change(mapping)


def test_json_floats_read_back():
    assert json_float("inf") == float("inf") and json_float("-inf") == -float("inf")
    assert json_float(1.5) == 1.5 and json_float(None) is None
