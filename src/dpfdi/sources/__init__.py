"""Where recordings come from and go to: CSV files in the documented schema."""

from __future__ import annotations

from dpfdi.sources.csv import read_recording, write_recording

__all__ = ["read_recording", "write_recording"]
