"""occmap: occupancy grid mapping with known poses, on the GPU (WGSL via
wgpu) and on the CPU, bit-exact between the two.

The Python package is a thin layer over the Rust library: the same engine,
readers and writers as the ``occmap`` command, so a map built here equals
the command's map of the same inputs cell for cell.

>>> import occmap
>>> m = occmap.map_files(["intel.gfs.log"], occmap.MapConfig(resolution=0.05))
>>> m.occupancy([[-7.625, -16.175, 0.0]])
array([1], dtype=int8)
"""

from ._occmap import (
    FREE,
    OCCUPIED,
    UNKNOWN,
    Map,
    MapConfig,
    Mapper,
    Pose,
    __version__,
    compare,
    load,
    map_files,
)
from .view import Viewer, view

# m.view(): the same as occmap.view(m) (the browser page of `occmap view`).
Map.view = view

__all__ = [
    "FREE",
    "OCCUPIED",
    "UNKNOWN",
    "Map",
    "MapConfig",
    "Mapper",
    "Pose",
    "__version__",
    "compare",
    "load",
    "map_files",
    "view",
    "Viewer",
]
