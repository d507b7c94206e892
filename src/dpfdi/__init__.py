"""dpfdi: sensor fault detection and isolation for dynamic-positioning thrusters.

The method is that of Ferreiro, Haro & Calvo, "On sensor FDI by functional and
physical redundancy applied to DP systems": two model-based functions estimate the
same mechanical quantity from the drive's electrical side (MVa) and from the
shaft/propeller side (MVr); evaluated again on the redundant instruments they give
MVa' and MVr'. A square rule-base matrix of pairwise consistency checks finds the
faulty group and a comparison with the twin instruments finds the faulty device.
"""

from __future__ import annotations

__all__ = ["__version__"]

__version__ = "0.1.0"
