"""The whole configuration of one plant, and what it builds.

:class:`PlantConfig` checks the references between tables (a group's function,
inputs and instruments; twins; names declared twice; enough groups to isolate) and
builds the :class:`~dpfdi.redundancy.system.System`, the detection settings and the
alarm priorities the supervisor runs with.
"""

from __future__ import annotations

import re
import tomllib
from collections.abc import Iterable

import pandas as pd
from pydantic import Field, ValidationError, model_validator

from dpfdi.configuration.messages import toml_message, validation_message
from dpfdi.configuration.opcua import OpcUaSection
from dpfdi.configuration.sections import (
    IDENTIFIER,
    SIMULATORS,
    AlarmSection,
    DetectionSection,
    FunctionSection,
    GroupSection,
    IdentificationSection,
    Identifier,
    InstrumentSection,
    Location,
    Problems,
    RecordingSection,
    Section,
    SystemSection,
    TrackingSection,
    VesselSection,
)
from dpfdi.detect.settings import DAY, DetectionSettings
from dpfdi.errors import ConfigError
from dpfdi.redundancy.system import Group, System
from dpfdi.supervisor.alarms import Priority
from dpfdi.supervisor.options import SupervisorOptions, TrackingOptions

__all__ = ["PlantConfig"]

#: Fewer groups than this cannot tell which one is wrong (``rules/isolate.py``).
MINIMUM_GROUPS = 3

Found = list[tuple[Location, str]]


class PlantConfig(Section):
    """A whole configuration file, read by ``load_config``.

    The ``[system]`` and ``[detection]`` tables are the attributes ``plant`` and
    ``target``; :meth:`system` and :meth:`detection` build what the library runs on.

    Examples
    --------
    >>> from dpfdi.configuration import default_config
    >>> config = default_config()
    >>> config.plant.name, config.columns()[:3]
    ('DP thruster', ('time', 'sp_q', 'ia'))
    >>> config.detection().false_alarm_interval / 86400.0
    90.0
    """

    plant: SystemSection = Field(alias="system")
    instruments: list[InstrumentSection] = Field(min_length=1)
    functions: dict[str, FunctionSection] = Field(min_length=1)
    groups: list[GroupSection]
    target: DetectionSection = Field(alias="detection")
    alarms: AlarmSection = AlarmSection()
    vessel: VesselSection | None = None
    tracking: TrackingSection | None = None
    variables: dict[Identifier, list[str]] = {}
    recording: RecordingSection = RecordingSection()
    identification: IdentificationSection = IdentificationSection()
    opcua: OpcUaSection | None = None

    @model_validator(mode="after")
    def _references(self) -> PlantConfig:
        problems = _instrument_problems(self.instruments) + _group_problems(self)
        problems += _simulation_problems(self) + _variable_problems(self)
        problems += _prior_problems(self)
        if problems:
            raise Problems(*problems)
        return self

    @classmethod
    def from_toml_text(cls, text: str, source: str = "<config>") -> PlantConfig:
        """Parse and check a configuration.

        Raises
        ------
        ConfigError
            One line ``SOURCE: FIELD: problem``, the first problem found and how many
            more there are; ``SOURCE: line L, column C: ...`` for a TOML syntax error.
        """
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as error:
            raise ConfigError(toml_message(error, source)) from None
        try:
            return cls.model_validate(data)
        except ValidationError as error:
            raise ConfigError(validation_message(error, cls, source)) from None

    def system(self) -> System:
        """The supervised system: functions, groups, twins, noise, variables, notes,
        the parameters' priors and variation.

        Every declared noise is passed on, also a twinned instrument's: identification
        estimates a twin's noise from the difference with its twin only where none is
        declared (and reports the estimate beside a declared one).
        Without a ``[variables]`` table, instruments linked by twin relations measure
        one variable, named by the first.
        """
        twins = {i.name: i.twin for i in self.instruments if i.twin is not None}
        variables = ({name: tuple(sensors) for name, sensors in self.variables.items()}
                     if self.variables else _variables_from_twins(twins))
        priors: dict[str, tuple[str, float]] = {}
        variation: dict[str, tuple[float, float]] = {}
        for name, function in self.functions.items():
            for parameter, prior in function.priors.items():
                priors[f"{name}.{parameter}"] = (_qualified(prior.like, name), prior.ratio)
            for parameter, (adaptation, drift) in function.variation.items():
                variation[f"{name}.{parameter}"] = (adaptation, drift)
        return System(
            name=self.plant.name,
            functions={
                name: function.build(f"functions.{name}.expression")
                for name, function in self.functions.items()
            },
            groups=tuple(Group(g.name, g.function, dict(g.sensors)) for g in self.groups),
            twins=twins,
            noise={i.name: i.noise for i in self.instruments if i.noise is not None},
            notes={i.name: i.note for i in self.instruments if i.note is not None},
            quanta={i.name: i.quantum for i in self.instruments if i.quantum > 0},
            excitation={name: function.excitation for name, function in self.functions.items()
                        if function.excitation is not None},
            variables=variables,
            priors=priors,
            variation=variation,
        )

    def supervisor_options(
        self,
        *,
        source: str | None = None,
        confirmation_time: float = 60.0,
        tracking: bool | TrackingOptions | None = None,
        vessel: bool = False,
    ) -> SupervisorOptions:
        """How the supervisor of this plant runs.

        Parameters
        ----------
        source
            Name in events and alarms (default: the ``[system]`` name).
        confirmation_time
            Seconds every test must stay consistent before supervision starts.
        tracking
            On-line identification on or off, or its options; ``None`` takes the
            ``[tracking]`` table, and without one it is on for the thrusters of a
            vessel (``vessel``).
        vessel
            The plant is one thruster of a vessel.
        """
        return SupervisorOptions(
            source=source if source is not None else self.plant.name,
            confirmation_time=confirmation_time,
            identification_time=self.identification.duration,
            smoother_width=self.identification.smoother_width,
            communication_timeout=self.communication_timeout,
            priorities={k.replace("_", "-"): v for k, v in self.priorities.items()},
            ranges={i.name: i.range for i in self.instruments},
            units={i.name: i.unit for i in self.instruments},
            tracking=self._tracking(tracking, vessel),
            offsets=self.offsets,
        )

    def _tracking(
        self, option: bool | TrackingOptions | None, vessel: bool
    ) -> TrackingOptions | None:
        if isinstance(option, TrackingOptions):
            return option
        if option is None:
            return self.tracking_options(default=vessel)
        if not option:
            return None
        return self.tracking.options() if self.tracking is not None else TrackingOptions()

    def detection(self) -> DetectionSettings:
        """The false-alarm target and the isolation horizon."""
        target = self.target
        if target.false_alarms_per_day is not None:
            return DetectionSettings(DAY / target.false_alarms_per_day, horizon=target.horizon,
                                     unmeasured_load=target.unmeasured_load)
        return DetectionSettings(run_length=target.arl0, horizon=target.horizon,
                                 unmeasured_load=target.unmeasured_load)

    def tracking_options(self, default: bool = False) -> TrackingOptions | None:
        """The on-line identification's options; without ``[tracking]``, the defaults if
        ``default`` else none (the model stays as identified)."""
        if self.tracking is None:
            return TrackingOptions() if default else None
        return self.tracking.options() if self.tracking.enabled else None

    @property
    def priorities(self) -> dict[str, Priority]:
        """The priority of each kind of alarm (``sensor_fault``, ...)."""
        return dict(self.alarms.priorities)

    @property
    def communication_timeout(self) -> float:
        """Seconds of silence after which the connection is lost."""
        return self.alarms.communication_timeout

    def columns(self) -> tuple[str, ...]:
        """The columns a recording must have, the time column first."""
        return (self.recording.time, *(instrument.column for instrument in self.instruments))

    @property
    def offsets(self) -> dict[str, float]:
        """Each instrument's declared known offset, where it has one (instrument name)."""
        return {i.name: i.offset for i in self.instruments if i.offset != 0.0}

    def readings(self, table: pd.DataFrame) -> pd.DataFrame:
        """The recording as the instruments' readings: the columns renamed to instrument
        names, and every declared offset removed (``reading - offset``).

        >>> from dpfdi.configuration import example_text
        >>> config = PlantConfig.from_toml_text(example_text("pump").replace(
        ...     'twin = "t1"', 'twin = "t1"\\noffset = 0.5'), "pump.toml")
        >>> config.readings(pd.DataFrame({"t1": [20.0], "t2": [20.5]})).to_dict("list")
        {'t1': [20.0], 't2': [20.0]}
        """
        renamed = table.rename(columns={i.column: i.name for i in self.instruments})
        offsets = {name: offset for name, offset in self.offsets.items() if name in renamed}
        if offsets:
            renamed = renamed.assign(**{name: renamed[name] - offset
                                        for name, offset in offsets.items()})
        return renamed


def _variables_from_twins(twins: dict[str, str]) -> dict[str, tuple[str, ...]]:
    """Instruments linked by twin relations, as variables named by their first member.

    >>> _variables_from_twins({"a": "b", "b": "a"})
    {'a': ('a', 'b')}
    """
    variables: dict[str, tuple[str, ...]] = {}
    seen: set[str] = set()
    for device in twins:
        if device in seen:
            continue
        members = [device]
        frontier = [device]
        while frontier:
            current = frontier.pop()
            for a, b in twins.items():
                for x, y in ((a, b), (b, a)):
                    if x == current and y not in members:
                        members.append(y)
                        frontier.append(y)
        seen.update(members)
        variables[device] = tuple(members)
    return variables


def _qualified(parameter: str, function: str) -> str:
    """``function.parameter``; a bare name is a parameter of ``function``."""
    return parameter if "." in parameter else f"{function}.{parameter}"


def _variable_problems(config: PlantConfig) -> Found:
    instruments = {i.name for i in config.instruments}
    found: Found = []
    owner: dict[str, str] = {}
    for name, sensors in config.variables.items():
        for k, device in enumerate(sensors):
            where: Location = ("variables", name, k)
            if device not in instruments:
                found.append((where, f"unknown instrument {device!r}; the instruments are "
                              f"{_listed(instruments)}"))
            elif device in owner:
                found.append((where, f"{device!r} is also a sensor of {owner[device]!r}"))
            owner.setdefault(device, name)
        if not sensors:
            found.append((("variables", name), "a variable needs at least one instrument"))
    return found


def _prior_problems(config: PlantConfig) -> Found:
    names = {f"{f}.{p}" for f, function in config.functions.items()
             for p in function.parameter_names}
    found: Found = []
    for f, function in config.functions.items():
        for parameter, prior in function.priors.items():
            like = _qualified(prior.like, f)
            if like not in names:
                found.append((("functions", f, "priors", parameter, "like"),
                              f"unknown parameter {prior.like!r}; the parameters are "
                              f"{_listed(names)}"))
            elif like == f"{f}.{parameter}":
                found.append((("functions", f, "priors", parameter, "like"),
                              "a parameter cannot be tied to itself"))
    return found


def _simulation_problems(config: PlantConfig) -> Found:
    simulator = config.plant.simulator
    if simulator is None:
        return []
    signals = SIMULATORS[simulator]
    found: Found = []
    for k, instrument in enumerate(config.instruments):
        where: Location = ("instruments", k, "signal")
        if instrument.signal is None:
            found.append((where, f"required with simulator = {simulator!r}: the signal it "
                          f"reads, one of {', '.join(signals)}"))
        elif instrument.signal not in signals:
            found.append((where, f"the {simulator} simulation has no signal "
                          f"{instrument.signal!r}; it has {', '.join(signals)}"))
    return found


def _listed(names: Iterable[str]) -> str:
    return ", ".join(sorted(names)) or "none"


def _duplicates(values: list[str], where: str, key: str) -> Found:
    """Each value used again, at its later position, naming the first."""
    first: dict[str, int] = {}
    found: Found = []
    for k, value in enumerate(values):
        if value in first:
            found.append(((where, k, key),
                          f"{value!r} is also used by {where}[{first[value] + 1}]"))
        first.setdefault(value, k)
    return found


def _instrument_problems(instruments: list[InstrumentSection]) -> Found:
    found = _duplicates([i.name for i in instruments], "instruments", "name")
    found += _duplicates([i.column for i in instruments], "instruments", "column")
    by_name = {i.name: i for i in instruments}
    for k, instrument in enumerate(instruments):
        twin = instrument.twin
        where: Location = ("instruments", k, "twin")
        if twin is not None and twin not in by_name:
            found.append((where, f"unknown instrument {twin!r}; the instruments are "
                                 f"{_listed(by_name)}"))
        elif twin is not None and twin == instrument.name:
            found.append((where, "an instrument cannot be its own twin"))
        elif twin is not None and by_name[twin].twin != instrument.name:
            back = by_name[twin].twin
            named = f"names {back!r}" if back else "names no twin"
            found.append((where, f"twins must name each other, but {twin!r} {named}"))
        if twin is None and instrument.noise is None:
            found.append((("instruments", k, "noise"), "required for an instrument without a "
                          f"twin: the standard deviation of its noise in {instrument.unit!r}"))
    return found


def _group_problems(config: PlantConfig) -> Found:
    found: Found = []
    instruments = {i.name for i in config.instruments}
    if len(config.groups) < MINIMUM_GROUPS:
        found.append((("groups",), f"isolating a faulty group needs at least {MINIMUM_GROUPS} "
                      f"groups, got {len(config.groups)}"))
    found += _duplicates([g.name for g in config.groups], "groups", "name")
    for k, group in enumerate(config.groups):
        function = config.functions.get(group.function)
        if function is None:
            found.append((("groups", k, "function"), f"unknown function {group.function!r}; "
                          f"the functions are {_listed(config.functions)}"))
            continue
        roles = function.roles
        for role, device in group.sensors.items():
            where: Location = ("groups", k, "sensors", role)
            if role not in roles:
                found.append((where, f"function {group.function!r} has no input {role!r}; its "
                              f"inputs are {', '.join(roles)}"))
            elif device not in instruments:
                found.append((where, f"unknown instrument {device!r}; the instruments are "
                              f"{_listed(instruments)}"))
        missing = [role for role in roles if role not in group.sensors]
        if missing:
            found.append((("groups", k, "sensors"), f"function {group.function!r} also needs "
                          f"the input{'s' if len(missing) > 1 else ''} {', '.join(missing)}"))
        devices = list(group.sensors.values())
        repeated = sorted({device for device in devices if devices.count(device) > 1})
        if repeated:
            found.append((("groups", k, "sensors"), f"reads {', '.join(repeated)} for more than "
                          "one input"))
    for name in config.functions:
        if not re.match(IDENTIFIER, name):
            found.append((("functions", name), "a function name must be letters, digits and _, "
                          "not starting with a digit"))
        elif not any(group.function == name for group in config.groups):
            found.append((("functions", name), "no group evaluates this function"))
    return found
