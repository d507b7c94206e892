"""The thruster plant: parameters, propeller, drive/shaft/surge dynamics, profiles, simulation."""

from __future__ import annotations

from dpfdi.plant.parameters import ThrusterParameters
from dpfdi.plant.profiles import Profile, Ramp, StationKeeping, StepTest, make_profile
from dpfdi.plant.simulate import PlantRun, simulate

__all__ = [
    "PlantRun",
    "Profile",
    "Ramp",
    "StationKeeping",
    "StepTest",
    "ThrusterParameters",
    "make_profile",
    "simulate",
]
