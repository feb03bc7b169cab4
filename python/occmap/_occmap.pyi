"""Type stubs of the native module (see the docstrings at run time)."""

import os
import pathlib
from typing import Literal, Optional, Sequence, Union

import numpy as np
import numpy.typing as npt

__version__: str
UNKNOWN: int  # -1
FREE: int  # 0
OCCUPIED: int  # 1

PathLike = Union[str, os.PathLike]
ArrayLike = npt.ArrayLike
Vec3 = Union[Sequence[float], npt.NDArray[np.floating]]

class MapConfig:
    """The fields, defaults and checks of `occmap map`'s flags; a bad value
    raises ValueError naming the field, a wrong type TypeError."""

    def __init__(
        self,
        resolution: float = 0.05,
        max_range: float = 30.0,
        policy: Literal["per-scan", "per-ray"] = "per-scan",
        model: Literal["constant", "gaussian", "sonar"] = "constant",
        p_hit: float = 0.7,
        p_miss: float = 0.4,
        clamp_min: float = 0.1192,
        clamp_max: float = 0.971,
        counts: bool = False,
        *,
        min_range: float = 0.0,
        batch_scans: int = 32,
        sigma: float = 0.05,
        ignore_no_return: bool = False,
        dims: Optional[Literal["2d", "3d"]] = None,
    ) -> None: ...
    @property
    def resolution(self) -> float: ...
    @property
    def max_range(self) -> float: ...
    @property
    def min_range(self) -> float: ...
    @property
    def policy(self) -> str: ...
    @property
    def model(self) -> str: ...
    @property
    def p_hit(self) -> float: ...
    @property
    def p_miss(self) -> float: ...
    @property
    def clamp_min(self) -> float: ...
    @property
    def clamp_max(self) -> float: ...
    @property
    def counts(self) -> bool: ...
    @property
    def batch_scans(self) -> int: ...
    @property
    def sigma(self) -> float: ...
    @property
    def ignore_no_return(self) -> bool: ...
    @property
    def dims(self) -> Optional[str]: ...

class Mapper:
    """Builds a map from NumPy measurements; mapping releases the GIL."""

    def __init__(
        self, config: Optional[MapConfig] = None, backend: Literal["auto", "cpu", "gpu"] = "auto"
    ) -> None: ...
    def insert_pointcloud(self, points: ArrayLike, origin: Vec3) -> None:
        """points (N, 3) float32/float64 in the map frame, seen from origin (3,)."""
    def insert_laser_scan(
        self,
        ranges: ArrayLike,
        angle_min: float,
        angle_increment: float,
        pose: Vec3,
        range_min: float = 0.0,
        range_max: Optional[float] = None,
    ) -> None:
        """ranges (N,) float32/float64; pose (x, y, theta); readings >= range_max are no-returns."""
    def insert_depth(
        self,
        depth: ArrayLike,
        K: ArrayLike,
        pose: ArrayLike,
        depth_scale: float = 0.001,
        depth_trunc: Optional[float] = None,
        depth_stride: int = 1,
    ) -> None:
        """depth (H, W) uint16 (x depth_scale m) or float metres; K 3x3; pose 4x4 camera-to-map."""
    def map(self) -> Map:
        """The map so far; the mapper stays usable."""
    @property
    def stats(self) -> dict: ...
    @property
    def backend(self) -> Optional[str]: ...

class Map:
    @property
    def resolution(self) -> float: ...
    @property
    def dims(self) -> str: ...
    @property
    def config(self) -> MapConfig: ...
    def save(self, path: PathLike, slice: Optional[float] = None, log_odds: bool = False) -> list[pathlib.Path]:
        """.occ, .bt, .pgm/.yaml, .npy by extension; returns the paths written."""
    def to_numpy(
        self, layer: Literal["probability", "logodds"] = "probability", slice: Optional[float] = None
    ) -> tuple[npt.NDArray[np.float32], tuple[float, float, float], float]:
        """(array, origin, resolution), as the .npy export; NaN = unknown."""
    def occupancy(self, points: ArrayLike, probability: bool = False) -> Union[npt.NDArray, int, float]:
        """int8 states (UNKNOWN/FREE/OCCUPIED) or probabilities of (N, 3) points."""
    def query(self, point: Vec3) -> dict:
        """state, probability, cell, center of one point (as `occmap query --json`)."""
    def cast_ray(self, origin: Vec3, direction: Vec3, max_range: Optional[float] = None) -> Optional[dict]:
        """First occupied cell along the ray: cell, center, distance, probability; or None."""
    def cells(
        self,
        which: Literal["occupied", "free", "known"] = "occupied",
        box: Optional[tuple[Vec3, Vec3]] = None,
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """(centers (N, 3), probabilities (N,)) of the cells of one kind, optionally in a box."""
    def bounds(self) -> Optional[tuple[tuple[float, float, float], tuple[float, float, float]]]: ...
    def render_png(
        self,
        path: PathLike,
        style: Literal["map-server", "probability"] = "map-server",
        slice: Optional[Union[float, str]] = None,
        project: Optional[Literal["x", "y", "z"]] = None,
        heightmap: bool = False,
        estimate: Literal["logodds", "ml", "map", "mean"] = "logodds",
        annotations: bool = True,
    ) -> tuple[int, int]:
        """A picture as `occmap render` draws it; one view of slice (metres or "z=1.2"), project, heightmap."""
    def info(self) -> dict:
        """The dict of `occmap info --json`."""

def load(path: PathLike) -> Map:
    """Any map format occmap reads (.occ, OctoMap .bt)."""

def compare(a: Map, b: Map) -> dict:
    """agree, differ, only_a, only_b, agreement, exact (as `occmap compare --json`)."""

def map_files(
    paths: Union[PathLike, Sequence[PathLike]],
    config: Optional[MapConfig] = None,
    backend: Literal["auto", "cpu", "gpu"] = "auto",
    *,
    format: Optional[str] = None,
    no_return: Optional[float] = None,
    pose: Literal["laser", "odom"] = "laser",
    skip_bad: bool = False,
    depth_scale: float = 0.001,
    depth_trunc: Optional[float] = None,
    depth_stride: int = 1,
    up: str = "z",
) -> Map:
    """Exactly what `occmap map PATHS...` does with the same flags."""
