"""Runs of the simulated rig played offline (plant + core, no processes), calibrated the way
``calibrate`` does it, shared by the tests of calibration, control and experiments.

A calibration is fitted on a paper run of the plant on seed CALIBRATION_SEED; predictions
are checked on runs of another seed, PREDICTION_SEED. The plant is rate-independent, so a
fast indexer gives the readings of the default one in fewer steps.
"""
from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import numpy as np

import worktree  # noqa: F401  (the working tree's packages first)
from conftest import errors_deg, paper_tubes as tubes  # noqa: F401  (the shared helpers, as runs.*)
from ctr_model.reading import readings_along, relaxed_state
from ctr_rig_driver.analysis.calibration import model_twist
from ctr_rig_driver.analysis.reading_calibration import (CalibrationRun, fit_reading,
                                                         write_parameter_file)
from ctr_rig_driver.experiment.protocol import Protocol
from ctr_rig_driver.sim.parameters import PlantParameters
from ctr_rig_driver.sim.plant import RigPlant, sweep_readings

CONFIG = worktree.CONFIG
CALIBRATION_SEED = 0
PREDICTION_SEED = 1
RANDOM_PROTOCOL_SEED = 7


@lru_cache(maxsize=None)
def _inputs(kind: str) -> tuple:
    options = {'random': {'kind': 'random', 'seed': RANDOM_PROTOCOL_SEED}}.get(kind, {'kind': kind})
    return tuple(x for _, x, _ in Protocol(**options).steps())


def inputs(kind: str) -> np.ndarray:
    """Every step's input (rad) of the protocol ``kind`` (paper, minor-loops, random)."""
    return np.asarray(_inputs(kind))


@lru_cache(maxsize=None)
def _readings(kind: str, seed: int, hysteresis_model: str) -> tuple:
    plant = RigPlant(PlantParameters(seed=seed, rotation_rate=1000.0,
                                     hysteresis_model=hysteresis_model))
    return tuple(sweep_readings(plant, inputs(kind)))


def readings(kind: str, seed: int = PREDICTION_SEED,
             hysteresis_model: str = 'prandtl_ishlinskii') -> np.ndarray:
    """The plant's disk readings (rad) along the protocol ``kind``, from a reset rig."""
    return np.asarray(_readings(kind, seed, hysteresis_model))


@lru_cache(maxsize=None)
def calibration(hysteresis_model: str = 'prandtl_ishlinskii', kind: str = 'auto'):
    """The reading calibration of a paper run on the calibration seed."""
    run = CalibrationRun(inputs('paper'), readings('paper', CALIBRATION_SEED, hysteresis_model),
                         0.0, f'paper run, plant seed {CALIBRATION_SEED}')
    return fit_reading(tubes(), [run], kind)


def predicted(cal, kind: str) -> np.ndarray:
    """The calibrated model's predicted readings (rad) along ``kind``, relaxed at the start."""
    path = model_twist(tubes(), inputs(kind), 0.0, cal.shear_modulus_scale)
    model = cal.fit.model
    return readings_along(model, relaxed_state(model, path[0]), path)[0]


def calibrated_config(folder: Path, hysteresis_model: str = 'prandtl_ishlinskii') -> Path:
    """The parameter file ``calibrate --write-config`` writes for that calibration."""
    path = Path(folder) / f'calibrated_{hysteresis_model}.yaml'
    if not path.exists():
        write_parameter_file(path, CONFIG, calibration(hysteresis_model), tubes())
    return path
