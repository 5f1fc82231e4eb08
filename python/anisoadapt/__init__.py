"""anisoadapt: anisotropic metric-based mesh adaptation for L-infinity optimal P1 interpolation."""
from anisoadapt._core import MeshTopologyError

__all__ = ["MeshTopologyError"]
