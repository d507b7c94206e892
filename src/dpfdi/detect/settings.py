"""How often a false alarm may occur, and the per-test average run lengths it implies."""

from __future__ import annotations

from dataclasses import dataclass

from dpfdi.checks import above, positive

__all__ = ["DAY", "DetectionSettings"]

#: Seconds per day.
DAY = 86_400.0


@dataclass(frozen=True)
class DetectionSettings:
    """False-alarm target of a supervised system (one thruster).

    Attributes
    ----------
    false_alarm_interval : float
        Mean time between false alarms of the whole system [s]. The default,
        90 days, keeps a thruster below one false alarm per 30 days of operation
        with a margin of three for what simulation cannot show.
    run_length : float or None
        When given, the ARL0 of every single test in samples of the recording,
        overriding ``false_alarm_interval`` (used to check the calibration at
        measurable targets such as 1e5).
    horizon : float
        After the first inconsistency, how long the rule matrix may take to show a
        single group's pattern before the verdict is "ambiguous" [s]. A slow drift
        against an unmeasured load takes about two minutes to tell its twins apart.
    unmeasured_load : bool
        The load between the two model functions moves with an input no instrument
        measures (a thruster's inflow at sea). Pairs of groups of different functions
        then detect nothing: a sensor fault is detected where it parts twins, and the
        functional relation only tells which twin, by
        :func:`~dpfdi.rules.attribution.attribute`. Applies to systems of two
        functions whose every group has a twin group; others keep every pair's tests.

    Examples
    --------
    >>> settings = DetectionSettings()
    >>> f"{settings.test_run_length(tests=20, sample_rate=10.0):.3g}"
    '1.56e+09'
    """

    false_alarm_interval: float = 90 * DAY
    run_length: float | None = None
    horizon: float = 240.0
    unmeasured_load: bool = True

    def __post_init__(self) -> None:
        positive("DetectionSettings", "false_alarm_interval", self.false_alarm_interval)
        if self.run_length is not None:
            above("DetectionSettings", "run_length", self.run_length, 1.0)
        positive("DetectionSettings", "horizon", self.horizon)

    def test_run_length(self, tests: int, sample_rate: float) -> float:
        """ARL0 of each test in samples: the system's budget shared equally by ``tests`` tests."""
        if self.run_length is not None:
            return self.run_length
        return self.false_alarm_interval * sample_rate * max(tests, 1)
