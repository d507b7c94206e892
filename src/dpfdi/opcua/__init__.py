"""Live supervision over OPC UA (asyncua).

The simulated vessel, the source, the publisher.

``dpfdi sim-server`` serves the simulated vessel's instruments
(:mod:`~dpfdi.opcua.simserver`); ``dpfdi run --source opcua:URL`` reads them
(:mod:`~dpfdi.opcua.source`), aligns them to the model's sample times
(:mod:`~dpfdi.opcua.align`) and feeds the supervisor (:mod:`~dpfdi.opcua.live`);
``--publish URL`` serves the validated signals, the scheduler's state and the
alarms as OPC UA Alarms & Conditions (:mod:`~dpfdi.opcua.publisher`). The
configuration's ``[opcua]`` table is :class:`~dpfdi.configuration.opcua.OpcUaSection`.
Importing this package does not import asyncua.
"""

from __future__ import annotations

__all__: list[str] = []
