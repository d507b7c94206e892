"""Samples a replay read ahead taken by the supervisor at once, while nothing happens.

Inside a span its monitor has planned (:mod:`~dpfdi.supervisor.quiet`), a sample raises
no evidence; supervising, checking the safe condition before its end or awaiting a repair
(before the fault's estimate is refined), with samples a period apart and nothing for
the tracker to learn yet, the supervisor then only keeps the sample: its history, the
tracker's row, the monitor's count, the time, and what the validated signals of the
last one need. :func:`take_quiet` does that for many samples in one call, with the
state :meth:`Supervisor.step <dpfdi.supervisor.scheduler.Supervisor.step>` leaves after
each of them; any sample that needs more stops it, and is stepped alone.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from dpfdi.supervisor.options import Phase

__all__ = ["keep_for_validation", "quiet_room", "take_quiet", "validation_context"]

#: Phases in which a quiet sample changes nothing but the memory.
_QUIET_PHASES = (Phase.SUPERVISING, Phase.SAFE_CHECK, Phase.AWAITING_REPAIR)


def take_quiet(supervisor: Any, times: Sequence[float],
               readings: Sequence[Any]) -> int:
    """Take the first of these samples (announced to the monitor, their times finite) that
    need nothing but keeping, all of them at most; return how many were taken."""
    count = min(len(times), quiet_room(supervisor))
    if count == 0:
        return 0
    monitor, tracker = supervisor.monitor, supervisor.tracker
    period = 1.0 / supervisor.model.sample_rate
    last = supervisor.last_time
    ends = float("inf") if supervisor.refine_at is None else supervisor.refine_at
    if supervisor.phase is Phase.SAFE_CHECK:
        ends = min(ends, supervisor.phase_since + supervisor.options.confirmation_time)
    taken = 0
    for time in times[:count]:
        if not last < time <= last + 1.5 * period or time >= ends:
            break  # a gap or a repeated time, the safe check confirmed or the fault's
            # estimate due: stepped alone
        last = time
        taken += 1
    if taken == 0:
        return 0
    # Whether a fault was suspected before each of them (as the tracker asks at each).
    suspected = tracker is not None and (supervisor.phase is Phase.AWAITING_REPAIR
                                         or monitor.ahead.suspicious_over(taken))
    if not monitor.ahead.take(times[:taken], readings[:taken]):
        return 0
    samples = list(zip(times[:taken], monitor.ahead.rows(taken), strict=True))
    if tracker is not None:
        tracker.keep(samples, suspected=suspected)
    history = supervisor.history
    history.extend(samples)
    horizon = supervisor.options.history
    while last - history[0][0] > horizon:
        history.popleft()
    supervisor.last_time = last
    keep_for_validation(supervisor, last, readings[taken - 1], monitor)
    return taken


def quiet_room(supervisor: Any) -> int:
    """How many of the next samples :func:`take_quiet` could take at most."""
    monitor = supervisor.monitor
    if (monitor is None or supervisor.phase not in _QUIET_PHASES
            or supervisor.communication_lost
            or supervisor.options.offsets or supervisor.last_time is None
            or supervisor.model is None or tuple(monitor.devices) != supervisor.columns):
        return 0
    count = monitor.ahead.quiet_ahead()
    tracker = supervisor.tracker
    if tracker is not None:
        if tracker.started is None or tracker.source != supervisor.columns:
            return 0
        count = min(count, tracker.room())  # the sample that completes a chunk: alone
    return count


def keep_for_validation(supervisor: Any, time: float, reading: Mapping[str, float],
                        monitor: Any) -> None:
    """Keep what the validated signals of the sample need, as it is now (the reading
    copied: a caller may reuse its mapping); they are computed when
    :attr:`Supervisor.latest <dpfdi.supervisor.scheduler.Supervisor.latest>` is read."""
    supervisor._to_validate = (time, supervisor.system.variables, dict(reading),
                               *validation_context(supervisor, monitor))


def validation_context(supervisor: Any, monitor: Any) -> tuple[Any, ...]:
    """What :func:`~dpfdi.supervisor.validated.validate` needs besides a sample's time,
    variables and reading: the devices unhealthy (isolated, or also out of range),
    whether a fault is pending, the virtual sensors and the devices isolated (discarded or
    awaiting repair). The sets are kept while none of them changes."""
    key = (len(supervisor.substitutions), supervisor.fault_device, id(monitor.out_of_range),
           len(monitor.out_of_range))
    if supervisor._health_key != key:
        isolated = {d for d, _ in supervisor.substitutions}
        if supervisor.fault_device is not None:
            isolated.add(supervisor.fault_device)
        supervisor._health_key = key
        supervisor._health_sets = (isolated, isolated | set(monitor.out_of_range))
    isolated, unhealthy = supervisor._health_sets
    model = supervisor.model
    return (unhealthy, supervisor.phase is Phase.FAULT_DETECTED,
            model.virtual if model else {}, isolated)
