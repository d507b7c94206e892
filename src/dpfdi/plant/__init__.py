"""The plant: one thruster (drive, shaft, propeller, surge), profiles, and the DP vessel with
four thrusters in wind, current and waves."""

from __future__ import annotations

from dpfdi.plant.environment import Weather
from dpfdi.plant.parameters import ThrusterParameters
from dpfdi.plant.profiles import Profile, Ramp, StationKeeping, StepTest, make_profile
from dpfdi.plant.simulate import PlantRun, simulate
from dpfdi.plant.vessel import Fouling, ThrusterLayout, VesselParameters, VesselRun, simulate_vessel

__all__ = [
    "Fouling",
    "PlantRun",
    "Profile",
    "Ramp",
    "StationKeeping",
    "StepTest",
    "ThrusterLayout",
    "ThrusterParameters",
    "VesselParameters",
    "VesselRun",
    "Weather",
    "make_profile",
    "simulate",
    "simulate_vessel",
]
