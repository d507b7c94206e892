"""The tables of a configuration file, one pydantic model each.

Every model refuses unknown fields and values of the wrong type (strict mode: a
number written as text is an error, not a guess), and checks what concerns its own
fields; the references between tables are checked by
:class:`~dpfdi.configuration.plant.PlantConfig`. A problem found across fields is
raised as :class:`Problems` carrying the path of the field it concerns, so that the
message names ``instruments[4].valid_range`` rather than the whole entry.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from dpfdi.errors import ConfigError, Problems
from dpfdi.redundancy.expression_function import ExpressionFunction
from dpfdi.redundancy.functions import ThrusterActive, ThrusterReactive
from dpfdi.redundancy.model_function import ModelFunction
from dpfdi.supervisor.alarms import Priority
from dpfdi.supervisor.options import TrackingOptions

_TRACKING = TrackingOptions()

__all__ = [
    "BUILTINS",
    "IDENTIFIER",
    "AlarmSection",
    "DetectionSection",
    "FunctionSection",
    "GroupSection",
    "IdentificationSection",
    "InstrumentSection",
    "Location",
    "PriorSection",
    "RecordingSection",
    "PrioritySection",
    "Problems",
    "Section",
    "SIMULATORS",
    "SystemSection",
]

#: The built-in model functions, by the name ``builtin = "..."`` takes.
BUILTINS: dict[str, type[ModelFunction]] = {
    "thruster.active": ThrusterActive,
    "thruster.reactive": ThrusterReactive,
}
#: Names of instruments, functions, inputs and parameters: a letter or _, then letters,
#: digits and _, so that they can appear in expressions and CSV headers.
IDENTIFIER = r"^[A-Za-z_][A-Za-z0-9_]*$"
Identifier = Annotated[str, Field(pattern=IDENTIFIER)]
#: Where a field sits in the file, as pydantic gives it: ``("groups", 2, "sensors")``.
Location = tuple[str | int, ...]


class Section(BaseModel):
    """Base of every table: strict, closed, immutable.

    Unknown fields, wrong types and non-finite numbers are refused.
    """

    model_config = ConfigDict(extra="forbid", strict=True, frozen=True, allow_inf_nan=False)


#: The plants dpfdi can simulate (``[system] simulator``), and the signals of each one's
#: response (:class:`~dpfdi.plant.response.Response`) an instrument may read. Written out,
#: not imported: reading a configuration does not import the simulations.
SIMULATORS: dict[str, tuple[str, ...]] = {
    "thruster": ("setpoint", "torque", "speed", "surge", "thrust", "propeller_torque",
                 "current", "voltage"),
    "pump": ("speed", "flow", "pressure", "temperature", "shaft_power", "current", "voltage"),
}


class SystemSection(Section):
    """``[system]``: name, sample rate [Hz], description and simulator.

    ``simulator`` names the built-in simulation of this plant (``dpfdi simulate``);
    a plant that is only recorded has none.
    """

    name: str = Field(min_length=1)
    sample_rate: float = Field(default=10.0, gt=0)
    description: str = ""
    simulator: Literal["thruster", "pump"] | None = None


class InstrumentSection(Section):
    """One ``[[instruments]]`` entry; ``column`` defaults to the name.

    ``noise`` is the standard deviation of the reading's noise in ``unit``. When it is
    declared it is used, also on an instrument with a twin; a twin may leave it out,
    and identification then estimates it from the difference of the two (the model
    reports that estimate beside a declared value). ``offset`` is a twin's known
    constant offset in ``unit`` (the reading is the variable plus it, say a
    transmitter mounted lower): it is removed from every reading as it enters, so
    neither the comparison with the twin nor the model functions see it.
    ``signal`` is the simulated plant's signal the instrument reads (with
    ``[system] simulator``; the simulated reading includes the offset). ``note`` says
    why no group reads it, for the isolability report.
    """

    name: Identifier
    column: str = Field(min_length=1)
    unit: str
    noise: float | None = Field(default=None, ge=0)
    quantum: float = Field(default=0.0, ge=0)
    valid_range: list[float] = Field(min_length=2, max_length=2)
    sample_rate: float | None = Field(default=None, gt=0)
    twin: str | None = None
    offset: float = 0.0
    signal: Identifier | None = None
    note: str | None = None

    @model_validator(mode="before")
    @classmethod
    def _default_column(cls, data: Any) -> Any:
        if isinstance(data, dict) and "column" not in data and isinstance(data.get("name"), str):
            return {**data, "column": data["name"]}
        return data

    @model_validator(mode="after")
    def _ordered_range(self) -> InstrumentSection:
        low, high = self.valid_range
        if not low < high:
            raise Problems((("valid_range",), f"low {low:g} must be below high {high:g}"))
        return self

    @model_validator(mode="after")
    def _offset_of_a_twin(self) -> InstrumentSection:
        if self.offset == 0.0:
            return self
        if self.twin is None:
            raise Problems((("offset",), "a known offset is a twin's, removed before the "
                            "comparison with its twin: declare twin = '...' too, or correct "
                            "the reading at its source"))
        low, high = self.valid_range
        if abs(self.offset) >= high - low:
            raise Problems((("offset",), f"{self.offset:g} {self.unit} is not within the "
                            f"width of valid_range ({high - low:g} {self.unit})"))
        return self

    @property
    def range(self) -> tuple[float, float]:
        """``(low, high)`` of a valid reading, in ``unit``."""
        return self.valid_range[0], self.valid_range[1]


class PriorSection(Section):
    """A parameter the data may not excite, tied to another: ``{ like, ratio }``.

    ``like`` is a parameter of the same function, or ``function.parameter``; the
    tie is used only when the data leave the parameter undetermined.
    """

    like: str = Field(min_length=1)
    ratio: float = Field(gt=0)


class FunctionSection(Section):
    """``[functions.NAME]``: a built-in function or an expression.

    An expression has inputs and parameters; it is compiled, and checked to be linear
    in its parameters, when the file is read. ``variation`` gives, per parameter, how
    it may vary in operation relative to its value, ``[adaptation, drift]``: the
    standard deviation of its change from the identified value to the operating
    condition, and of its drift over one tracking memory; ``priors`` ties a
    parameter to another (:class:`PriorSection`); ``excitation`` says, in the plant's
    words, what data identify the function (the advice when they do not).
    """

    builtin: Literal["thruster.active", "thruster.reactive"] | None = None
    expression: str | None = None
    inputs: list[Identifier] | None = None
    parameters: list[Identifier] | None = None
    variation: dict[str, Annotated[list[Annotated[float, Field(ge=0)]],
                                   Field(min_length=2, max_length=2)]] = {}
    priors: dict[str, PriorSection] = {}
    excitation: str | None = None

    @model_validator(mode="after")
    def _one_kind(self) -> FunctionSection:
        kinds = f"either builtin = {' or '.join(map(repr, BUILTINS))} or expression = '...'"
        if (self.builtin is None) == (self.expression is None):
            raise Problems(((), f"give {kinds}, not {'both' if self.builtin else 'neither'}"))
        if self.builtin is not None:
            builtin = BUILTINS[self.builtin]
            for key, fixed in (("inputs", builtin.roles), ("parameters", builtin.parameters)):
                if getattr(self, key) is not None:
                    listed = ", ".join(fixed)
                    raise Problems(((key,), f"{self.builtin} fixes its {key} ({listed})"))
            return self
        if self.inputs is None:
            raise Problems((("inputs",), "an expression needs its input roles, e.g. ['flow']"))
        for key in ("inputs", "parameters"):
            names: list[str] = getattr(self, key) or []
            repeated = sorted({name for name in names if names.count(name) > 1})
            if repeated:
                raise Problems(((key,), f"{', '.join(repeated)} declared twice"))
        try:
            self.build()
        except ConfigError as error:
            raise Problems((("expression",), str(error).removeprefix("expression: "))) from None
        return self

    @model_validator(mode="after")
    def _known_parameters(self) -> FunctionSection:
        names = self.parameter_names
        for key in ("variation", "priors"):
            for name in getattr(self, key):
                if name not in names:
                    raise Problems(((key, name), f"unknown parameter {name!r}; the function's "
                                    f"parameters are {', '.join(names) or 'none'}"))
        return self

    @property
    def parameter_names(self) -> tuple[str, ...]:
        """The function's parameters, unqualified."""
        if self.builtin is not None:
            return BUILTINS[self.builtin].parameters
        return tuple(self.parameters or ())

    @property
    def roles(self) -> tuple[str, ...]:
        """The input roles a group must map to instruments."""
        if self.builtin is not None:
            return BUILTINS[self.builtin].roles
        return tuple(self.inputs or ())

    def build(self, field: str = "expression") -> ModelFunction:
        """The model function; ``field`` names the expression in errors."""
        if self.builtin is not None:
            return BUILTINS[self.builtin]()
        assert self.expression is not None, "checked by the validator"
        return ExpressionFunction(
            self.expression, self.inputs or (), self.parameters or (), field=field
        )


class GroupSection(Section):
    """One ``[[groups]]`` entry: a function evaluated on instruments.

    ``sensors`` maps each input role of the function to an instrument.
    """

    name: str = Field(min_length=1)
    function: str
    sensors: dict[str, str] = Field(min_length=1)


class DetectionSection(Section):
    """``[detection]``: the false-alarm target, the horizon, the unmeasured load.

    The target is a rate per day or each test's ARL0 in samples.
    One of the two is required: how often a false alarm may wake the operator is a
    decision for whoever commissions the plant, not a default.
    """

    false_alarms_per_day: float | None = Field(default=None, gt=0)
    arl0: float | None = Field(default=None, gt=1)
    horizon: float = Field(default=240.0, gt=0)
    unmeasured_load: bool = True

    @model_validator(mode="after")
    def _one_target(self) -> DetectionSection:
        if (self.false_alarms_per_day is None) == (self.arl0 is None):
            amount = "not both" if self.arl0 is not None else "one is required"
            raise Problems(((), f"give either false_alarms_per_day or arl0, {amount}"))
        return self


class PrioritySection(Section):
    """``[alarms.priorities]``: the ISA-18.2 priority of each kind."""

    sensor_fault: Priority = Field(default=Priority.HIGH, strict=False)
    communication_loss: Priority = Field(default=Priority.HIGH, strict=False)
    range: Priority = Field(default=Priority.MEDIUM, strict=False)
    process_change: Priority = Field(default=Priority.LOW, strict=False)
    reconfigured: Priority = Field(default=Priority.LOW, strict=False)


class VesselSection(Section):
    """``[vessel]``: the thrusters supervised together; a recording's columns are the
    instruments' columns prefixed by the thruster's name and a dot (``T1.ia``)."""

    thrusters: list[Identifier] = Field(min_length=1)

    @model_validator(mode="after")
    def _unique(self) -> VesselSection:
        repeated = sorted({t for t in self.thrusters if self.thrusters.count(t) > 1})
        if repeated:
            raise Problems((("thrusters",), f"thruster {repeated[0]!r} is listed twice"))
        return self


class RecordingSection(Section):
    """``[recording]``: how a recording file is written.

    ``separator`` between fields; the ``time`` column in ``seconds`` or as ISO 8601
    dates and times (``time_format = "iso"``); with ``resample``, samples at irregular
    times are put on the ``[system] sample_rate`` grid by linear interpolation, and a
    gap longer than ``largest_gap`` seconds is refused rather than bridged.
    """

    separator: str = Field(default=",", min_length=1, max_length=1)
    time: str = Field(default="time", min_length=1)
    time_format: Literal["seconds", "iso"] = "seconds"
    resample: bool = False
    largest_gap: float = Field(default=5.0, gt=0)


class IdentificationSection(Section):
    """``[identification]``: the model's identification, from a file or on line.

    ``duration`` is how much of the stream's opening step test the supervisor
    identifies from when it starts without a model [s]; ``smoother_width`` the
    Gaussian filter's standard deviation [s], which should span a few samples and stay
    short against the plant's fastest dynamics.
    """

    duration: float = Field(default=600.0, gt=0)
    smoother_width: float = Field(default=0.3, gt=0)


class TrackingSection(Section):
    """``[tracking]``: on-line identification (see ``dpfdi.supervisor.tracking``).

    Times in seconds; ``false_alarm`` is the process-change test's probability that a
    healthy function is above its threshold at a given time."""

    enabled: bool = True
    adaptation_time: float = Field(default=_TRACKING.adaptation_time, ge=0)
    period: float = Field(default=_TRACKING.period, gt=0)
    memory: float = Field(default=_TRACKING.memory, gt=0)
    false_alarm: float = Field(default=_TRACKING.false_alarm, gt=0, lt=1)
    persistence: float = Field(default=_TRACKING.persistence, ge=0)
    block: float | None = Field(default=_TRACKING.block, ge=0)

    def options(self) -> TrackingOptions:
        """The supervisor's tracking options."""
        fields = self.model_dump(exclude={"enabled"})
        return TrackingOptions(**fields)


class AlarmSection(Section):
    """``[alarms]``: priorities and the communication timeout [s]."""

    priorities: PrioritySection = PrioritySection()
    communication_timeout: float = Field(default=2.0, gt=0)
