"""The plant: one thruster (drive, shaft, propeller, surge), profiles, and the DP vessel with
four thrusters in wind, current and waves.

Every model is a state derivative ``f(t, x, u, params)`` stepped by the one integrator
(:mod:`dpfdi.plant.integrate`); every simulation returns a :class:`Response`.
"""

from __future__ import annotations

from dpfdi.plant.environment import Weather
from dpfdi.plant.parameters import ThrusterParameters
from dpfdi.plant.profiles import Profile, Ramp, StationKeeping, StepTest, make_profile
from dpfdi.plant.response import Response
from dpfdi.plant.simulate import simulate
from dpfdi.plant.vessel import (
    Fouling,
    ThrusterLayout,
    VesselParameters,
    VesselSetup,
    simulate_vessel,
    thruster_response,
)

__all__ = [
    "Fouling",
    "Profile",
    "Ramp",
    "Response",
    "StationKeeping",
    "StepTest",
    "ThrusterLayout",
    "ThrusterParameters",
    "VesselParameters",
    "VesselSetup",
    "Weather",
    "make_profile",
    "simulate",
    "simulate_vessel",
    "thruster_response",
]
