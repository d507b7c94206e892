"""One communication-loss alarm per source link.

Every thruster's scheduler notices the silence on its own (the communication
timeout) and restarts its tests when samples come back; but what is lost is the
OPC UA link, which carries every thruster it serves, and an operator must see one
alarm that names it. :class:`LinkAlarms` is the alarm list of a live run: it files
every scheduler's communication-loss alarm under one alarm whose source is the
endpoint — raised by the first scheduler that notices the silence, cleared by the
first sample after the reconnection — and :meth:`LinkAlarms.link_events` gives that
alarm's events the endpoint as their source. A live run's samples reach every
thruster together, so the schedulers notice the silence together too.
"""

from __future__ import annotations

from collections.abc import Sequence

from dpfdi.supervisor.alarms import AlarmManager, Priority, Transitions
from dpfdi.supervisor.events import Event

__all__ = ["COMMUNICATION_LOSS", "LinkAlarms"]

#: The kind of the alarm (and the end of each scheduler's key for it).
COMMUNICATION_LOSS = "communication-loss"


class LinkAlarms(AlarmManager):
    """The alarm list of a live run on one source link.

    Examples
    --------
    >>> alarms = LinkAlarms.adopt(AlarmManager(), "opc.tcp://plc:4840")
    >>> for thruster in ("T1", "T2"):
    ...     _ = alarms.activate(f"{thruster}/communication-loss", time=4.0, source=thruster,
    ...                         sensor=None, kind="communication-loss",
    ...                         priority=Priority.HIGH, message="no sample for 4 s")
    >>> [(a.source, a.message) for a in alarms.alarms()]
    [('opc.tcp://plc:4840', 'opc.tcp://plc:4840: no sample for 4 s')]
    >>> [t.to_state.value for t in alarms.clear("T2/communication-loss", time=9.0,
    ...                                          reason="samples arrive again")]
    ['returned-unacknowledged']
    """

    def __init__(self) -> None:
        super().__init__()
        self.endpoint = ""
        #: Sequence number of the link's events (their key in the store).
        self.sequence = 0

    @classmethod
    def adopt(cls, alarms: AlarmManager, endpoint: str, sequence: int = 0) -> LinkAlarms:
        """The alarms of ``alarms`` (a restored checkpoint's) on ``endpoint``'s link."""
        adopted = cls.from_state(alarms.get_state())
        assert isinstance(adopted, cls)  # from_state builds its own class
        adopted.endpoint = endpoint
        adopted.sequence = sequence
        return adopted

    @property
    def key(self) -> str:
        """The link's alarm key."""
        return f"{self.endpoint}/{COMMUNICATION_LOSS}"

    def activate(
        self, key: str, *, time: float, source: str, sensor: str | None, kind: str,
        priority: Priority, message: str, repeat: bool = False,
    ) -> Transitions:
        """As :meth:`AlarmManager.activate`; a communication loss is the link's."""
        if kind == COMMUNICATION_LOSS:
            key, source, sensor = self.key, self.endpoint, None
            message = f"{self.endpoint}: {message}"
        return super().activate(key, time=time, source=source, sensor=sensor, kind=kind,
                                priority=priority, message=message, repeat=repeat)

    def clear(self, key: str, *, time: float, reason: str) -> Transitions:
        """As :meth:`AlarmManager.clear`; a communication loss is the link's."""
        if not key.endswith(f"/{COMMUNICATION_LOSS}") or key == self.key:
            return super().clear(key, time=time, reason=reason)
        # A thruster's own alarm of a record from before the link's alarm is cleared too.
        return (super().clear(self.key, time=time, reason=f"{self.endpoint}: {reason}")
                + super().clear(key, time=time, reason=reason))

    def link_events(self, events: Sequence[Event]) -> list[Event]:
        """``events`` with the link alarm's events from the endpoint."""
        linked = []
        for event in events:
            transition = event.data.get("transition")
            if event.kind == "alarm" and transition is not None and (
                    transition.get("key") == self.key):
                self.sequence += 1
                event = Event(event.time, event.kind, self.endpoint, str(transition["reason"]),
                              None, dict(event.data), self.sequence)
            linked.append(event)
        return linked
