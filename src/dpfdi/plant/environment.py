"""Weather on the DP vessel: gusting wind, current and slowly varying wave drift.

Directions are degrees in the NED frame: ``wind_from`` and ``wave_from`` are where
wind and waves come from (meteorological), ``current_towards`` is where the
current flows to (oceanographic, Fossen's beta_c). Loads are in the body frame
(x forward, y to starboard, N clockwise) at heading ``psi``.

Wind gusts. The longitudinal gust is an Ornstein–Uhlenbeck process (white noise
through a first-order filter) with standard deviation ``I·U`` (turbulence
intensity ``I``) and time constant ``T_g = L/(2·pi·sqrt(2)·U)``: its spectrum
``2·sigma²·T_g/(1 + (omega·T_g)²)`` has the corner frequency of Harris's
spectrum ``S(f) ∝ (2 + x²)^(-5/6)``, ``x = L·f/U``, at ``x = sqrt(2)``, with
Harris's length scale ``L = 1800 m``. It falls as ``f^-2`` above the corner
instead of ``f^-5/3``, which matters little below the DP loop's bandwidth. Gust
direction changes are not modelled.

Wind load (Fossen 2021, §10.1), with ``gamma`` the angle of the wind's origin
from the bow and ``q = ½·rho_a·V²``::

    X = -c_x·cos(gamma)·q·A_F,  Y = -c_y·sin(gamma)·q·A_L,  N = -c_n·sin(2·gamma)·q·A_L·L

Wave drift. The mean drift force on a fully reflecting wall of length ``l`` in
irregular waves is ``rho·g·sigma_zeta²·l`` with ``sigma_zeta = H_s/4``; the hull
takes the fractions ``c_x`` (over the beam), ``c_y`` (over the length) and a yaw
moment ``c_n·L²``, with the same angular forms as the wind. The slow variation
follows Newman's approximation: the force is proportional to the squared
envelope of the wave groups, whose two quadrature components are taken as
independent unit Ornstein–Uhlenbeck processes with the correlation time of the
groups. The squared envelope, normalised to mean 1, is exponentially
distributed, so the drift force never reverses. First-order wave motion of the hull
is not modelled (a DP system filters it out), but the water it and the waves' orbital
velocity move past each propeller is: an inflow at the propeller that does not push the
hull, the band-limited variation of :class:`~dpfdi.plant.inflow.Inflow` (periods 10 s
to 2 min) with the peak ``wave_inflow``, drawn independently for each thruster.

Current load: the drag of the water past the hull at the velocity relative to
the water ``(u_r, v_r) = (u, v) - (u_c, v_c)`` — linear damping, quadratic drag
(:class:`~dpfdi.plant.hull.VesselParameters`) and the Munk moment
``N = -(M_A22 - M_A11)·u_r·v_r``. At station it is the current load; it also
damps the vessel's own motion.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import TypeVar, overload

import numpy as np
from numpy.typing import NDArray

from dpfdi.errors import ConfigError
from dpfdi.plant.hull import VesselParameters

__all__ = [
    "WEATHER_PRESETS",
    "Weather",
    "WeatherSeries",
    "current_load",
    "current_velocity",
    "wave_drift_load",
    "weather_series",
    "wind_load",
]

FloatArray = NDArray[np.float64]
Value = TypeVar("Value", float, FloatArray)

GRAVITY = 9.81

#: Harris's length scale of the wind spectrum [m].
HARRIS_LENGTH_SCALE = 1800.0


@dataclass(frozen=True)
class Weather:
    """Mean wind, gusts, current and sea state.

    Attributes
    ----------
    wind_speed : float
        Mean wind speed at 10 m [m/s].
    wind_from : float
        Direction the wind comes from [deg, NED].
    turbulence_intensity : float
        Standard deviation of the gust over the mean wind speed.
    current_speed : float
        Current speed [m/s].
    current_towards : float
        Direction the current flows towards [deg, NED].
    wave_height : float
        Significant wave height H_s [m].
    wave_from : float
        Direction the waves come from [deg, NED].
    wave_group_time : float
        Correlation time of the wave-group envelope components [s].
    wave_inflow : float
        Peak of the inflow variation the waves and the vessel's wave-frequency motion
        give each propeller [m/s] (about 3 standard deviations).

    Examples
    --------
    >>> Weather.preset("moderate").wind_speed
    12.0
    >>> round(Weather.preset("moderate").gust_time_constant, 1)
    16.9
    """

    wind_speed: float = 12.0
    wind_from: float = 30.0
    turbulence_intensity: float = 0.12
    current_speed: float = 0.5
    current_towards: float = 240.0
    wave_height: float = 2.5
    wave_from: float = 15.0
    wave_group_time: float = 40.0
    wave_inflow: float = 0.05

    def __post_init__(self) -> None:
        for field in fields(self):
            value = getattr(self, field.name)
            if not math.isfinite(value):
                raise ConfigError(f"weather {field.name} must be finite, got {value!r}")
        for name in ("wind_speed", "turbulence_intensity", "current_speed", "wave_height",
                     "wave_inflow"):
            if getattr(self, name) < 0:
                raise ConfigError(f"weather {name} must not be negative, got {getattr(self, name)}")
        if self.wave_group_time <= 0:
            raise ConfigError(f"weather wave_group_time must be positive, got "
                              f"{self.wave_group_time}")

    @classmethod
    def preset(cls, name: str) -> Weather:
        """One of :data:`WEATHER_PRESETS`: "calm", "moderate" or "rough"."""
        if name not in WEATHER_PRESETS:
            raise ConfigError(
                f"unknown weather {name!r}; expected one of {', '.join(WEATHER_PRESETS)}"
            )
        return WEATHER_PRESETS[name]

    @property
    def gust_time_constant(self) -> float:
        """Time constant of the gust filter, matched to Harris's corner frequency [s]."""
        return HARRIS_LENGTH_SCALE / (2.0 * math.pi * math.sqrt(2.0) * max(self.wind_speed, 1.0))


#: Weather presets. Moderate: Beaufort 6, H_s 2.5 m, 1 knot of current; the
#: weather comes from 15–60° off a vessel heading north, so every thruster works.
WEATHER_PRESETS: dict[str, Weather] = {
    "calm": Weather(wind_speed=4.0, wind_from=40.0, turbulence_intensity=0.10,
                    current_speed=0.2, current_towards=250.0, wave_height=0.8,
                    wave_from=30.0, wave_group_time=30.0, wave_inflow=0.02),
    "moderate": Weather(),
    "rough": Weather(wind_speed=20.0, wind_from=20.0, turbulence_intensity=0.15,
                     current_speed=1.0, current_towards=220.0, wave_height=4.5,
                     wave_from=10.0, wave_group_time=50.0, wave_inflow=0.3),
}


@dataclass(frozen=True)
class WeatherSeries:
    """One realisation of the weather's random parts at the sample times.

    Attributes
    ----------
    time : sample times [s]; wind_speed : mean wind plus gust [m/s];
    drift_envelope : squared wave-group envelope, mean 1 [-].
    """

    time: FloatArray
    wind_speed: FloatArray
    drift_envelope: FloatArray


def _ornstein_uhlenbeck(
    count: int, step: float, time_constant: float, rng: np.random.Generator
) -> FloatArray:
    # Exact discretisation, started from the stationary distribution (unit variance).
    decay = math.exp(-step / time_constant)
    noise = rng.standard_normal(count)
    start = rng.standard_normal()
    from scipy.signal import lfilter  # imported here: scipy.signal is slow to import

    filtered, _ = lfilter([math.sqrt(1.0 - decay**2)], [1.0, -decay], noise, zi=[decay * start])
    return np.asarray(filtered)


def weather_series(weather: Weather, time: FloatArray, seed: int = 0) -> WeatherSeries:
    """Gusting wind speed and wave-drift envelope at equally spaced ``time``.

    >>> series = weather_series(Weather(), np.arange(0.0, 3600.0, 0.1), seed=1)
    >>> bool(abs(series.wind_speed.mean() - 12.0) < 1.0)
    True
    >>> bool(abs(series.drift_envelope.mean() - 1.0) < 0.3)
    True
    """
    time = np.asarray(time, dtype=float)
    if time.ndim != 1 or time.size < 2:
        raise ConfigError("weather_series needs at least two sample times")
    step = float(time[1] - time[0])
    rng = np.random.default_rng(seed)
    sigma = weather.turbulence_intensity * weather.wind_speed
    gust = sigma * _ornstein_uhlenbeck(time.size, step, weather.gust_time_constant, rng)
    wind = np.maximum(weather.wind_speed + gust, 0.0)
    first = _ornstein_uhlenbeck(time.size, step, weather.wave_group_time, rng)
    second = _ornstein_uhlenbeck(time.size, step, weather.wave_group_time, rng)
    envelope = 0.5 * (first**2 + second**2)
    return WeatherSeries(time=time, wind_speed=wind, drift_envelope=envelope)


@overload
def _angle_terms(gamma: float) -> tuple[float, float, float]: ...
@overload
def _angle_terms(gamma: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]: ...
def _angle_terms(gamma: float | FloatArray) -> tuple[float | FloatArray, ...]:
    # cos(gamma), sin(gamma), sin(2·gamma): math for floats (the per-sample loop), numpy else.
    if isinstance(gamma, np.ndarray):
        return np.cos(gamma), np.sin(gamma), np.sin(2.0 * gamma)
    return math.cos(gamma), math.sin(gamma), math.sin(2.0 * gamma)


def wind_load(
    wind_speed: Value, wind_from: float, heading: Value, vessel: VesselParameters
) -> tuple[Value, Value, Value]:
    """Wind force and moment (X, Y, N) in the body frame [N, N·m].

    ``heading`` is psi [rad]; floats or arrays. The vessel's own speed is
    neglected next to the wind.

    >>> x, y, n = wind_load(12.0, 0.0, 0.0, VesselParameters())   # head wind
    >>> round(x), round(y), round(n)
    (-15448, 0, 0)
    """
    cosine, sine, double = _angle_terms(math.radians(wind_from) - heading)
    v = vessel
    pressure = 0.5 * v.air_density * wind_speed * wind_speed
    surge = -v.wind_surge_coefficient * v.frontal_wind_area * pressure * cosine
    sway = -v.wind_sway_coefficient * v.lateral_wind_area * pressure * sine
    yaw = -v.wind_yaw_coefficient * v.lateral_wind_area * v.length * pressure * double
    return surge, sway, yaw


def wave_drift_load(
    weather: Weather, envelope: Value, heading: Value, vessel: VesselParameters
) -> tuple[Value, Value, Value]:
    """Slowly varying wave-drift force and moment (X, Y, N) [N, N·m].

    >>> x, y, n = wave_drift_load(Weather(wave_from=90.0), 1.0, 0.0, VesselParameters())
    >>> round(x), round(y / 1e3), round(n)   # beam sea from starboard pushes to port
    (0, -65, 0)
    """
    v = vessel
    cosine, sine, double = _angle_terms(math.radians(weather.wave_from) - heading)
    wall = v.water_density * GRAVITY * (weather.wave_height / 4.0) ** 2 * envelope
    surge = -v.drift_surge_coefficient * v.beam * wall * cosine
    sway = -v.drift_sway_coefficient * v.length * wall * sine
    yaw = -v.drift_yaw_coefficient * v.length**2 * wall * double
    return surge, sway, yaw


def current_velocity(weather: Weather, heading: float) -> tuple[float, float]:
    """Current velocity (u_c, v_c) in the body frame [m/s].

    >>> u, v = current_velocity(Weather(current_speed=1.0, current_towards=90.0), 0.0)
    >>> round(u, 6), round(v, 6)
    (0.0, 1.0)
    """
    relative = math.radians(weather.current_towards) - heading
    return weather.current_speed * math.cos(relative), weather.current_speed * math.sin(relative)


def current_load(
    relative_surge: Value, relative_sway: Value, yaw_rate: Value, vessel: VesselParameters
) -> tuple[Value, Value, Value]:
    """Hydrodynamic load of the flow past the hull (X, Y, N) [N, N·m].

    ``relative_surge`` and ``relative_sway`` are the vessel's velocity relative to
    the water (u - u_c, v - v_c). Works on floats and on arrays alike.

    >>> x, y, n = current_load(0.0, -0.5, 0.0, VesselParameters())  # 0.5 m/s beam current
    >>> round(x), round(y / 1e3), round(n)
    (0, 96, 0)
    """
    linear_surge, linear_sway, linear_yaw, drag_surge, drag_sway, drag_yaw, munk = (
        vessel.drag_coefficients
    )
    surge = -linear_surge * relative_surge - drag_surge * relative_surge * abs(relative_surge)
    sway = -linear_sway * relative_sway - drag_sway * relative_sway * abs(relative_sway)
    yaw = (-linear_yaw * yaw_rate - drag_yaw * yaw_rate * abs(yaw_rate)
           - munk * relative_surge * relative_sway)
    return surge, sway, yaw
