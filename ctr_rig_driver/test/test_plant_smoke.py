"""Colcon smoke test of the simulated plant (full suite: tests/ at the root)."""
import math

from ctr_rig_driver.sim.plant import RigPlant


def test_plant_reads_whole_degrees():
    plant = RigPlant()
    plant.command(rotation=math.radians(30))
    for _ in range(200):
        plant.step(0.005)
    reading = plant.reading()
    assert abs(reading.rotation_reading - math.radians(30)) < 1e-12
    assert abs(round(math.degrees(reading.disk_reading)) - math.degrees(reading.disk_reading)) < 1e-9
