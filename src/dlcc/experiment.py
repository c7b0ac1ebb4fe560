"""The whole simulation-against-experiment workflow in one call (the paper's Sec. 4).

1. "simulation": the scenario on dlcc's own ideal plant (no friction, ideal sensors, no delay);
2. "experiment": the scenario as given, typically on MuJoCo with friction, armature, sensor
   noise and control delay, standing in for the real arm; its encoder readings (the scenario's
   sensor model applied to the true angles) are written as measured.csv;
3. "compare": measured.csv against the simulation, as `dlcc compare` does.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from dlcc.compare import Comparison, compare_run
from dlcc.output import staged_folder, write_comparison, write_joint_log, write_simulation
from dlcc.runner import SimulationResult, simulate
from dlcc.scenario import PlantSpec, Scenario, load_scenario
from dlcc.sensors import Sensors


@dataclass(frozen=True)
class ExperimentResult:
    simulation: SimulationResult
    experiment: SimulationResult
    comparison: Comparison
    out: Path


def run_experiment(scenario: Scenario | str, out: str | Path) -> ExperimentResult:
    """Simulate ideally, 'measure' on the realistic plant, and compare; outputs under out."""
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    out = Path(out)
    ideal = replace(scenario, plant=PlantSpec(), sensors=Sensors(), control_delay_samples=0)
    simulation = simulate(ideal)
    experiment = simulate(scenario)
    encoder = replace(scenario.sensors, velocity_noise=0.0, seed=scenario.sensors.seed + 1)
    measured_q, _ = encoder.measure(np.random.default_rng(encoder.seed), experiment.q,
                                    experiment.qd)
    with staged_folder(out) as stage:  # the four parts appear together or not at all
        write_simulation(simulation, stage / "simulation")
        write_simulation(experiment, stage / "experiment")
        measured = write_joint_log(stage / "measured.csv", experiment.t, measured_q)
        comparison = compare_run(stage / "simulation", measured)
        comparison.summary.update({"run_dir": str(out / "simulation"),
                                   "measured": str(out / "measured.csv")})
        write_comparison(comparison, stage / "compare")
    return ExperimentResult(simulation=simulation, experiment=experiment,
                            comparison=comparison, out=out)
