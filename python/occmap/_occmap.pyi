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

PoseLike = Union["Pose", ArrayLike, tuple[Vec3, Sequence[float]]]

class Pose:
    """World-from-sensor: Pose(4x4), Pose(xyz, quat_xyzw), Pose((xyz, quat_xyzw)) or Pose((x, y, theta))."""

    def __init__(self, pose: PoseLike, quat_xyzw: Optional[Sequence[float]] = None) -> None: ...
    @property
    def matrix(self) -> npt.NDArray[np.float64]: ...
    @property
    def translation(self) -> tuple[float, float, float]: ...
    @property
    def quat_xyzw(self) -> tuple[float, float, float, float]: ...
    def __eq__(self, other: object) -> bool: ...

class MapConfig:
    """The fields, defaults and checks of `occmap map`'s flags; a bad value
    raises ValueError naming the field, a wrong type TypeError. Equal configs
    compare equal; configs pickle and copy."""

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
    def __eq__(self, other: object) -> bool: ...

class Mapper:
    """Builds a map from NumPy measurements; mapping releases the GIL, calls
    from several threads run one at a time, Ctrl-C stops a long insert and
    leaves the mapper as it was. Pickles as its map so far."""

    def __init__(
        self,
        config: Optional[MapConfig] = None,
        backend: Literal["auto", "cpu", "gpu"] = "auto",
        up: Literal["x", "y", "z", "-x", "-y", "-z"] = "z",
    ) -> None: ...
    def insert_pointcloud(self, points: ArrayLike, origin: Optional[Vec3] = None, *, pose: Optional[PoseLike] = None) -> None:
        """points (N, 3): in the map frame seen from origin (3,), or in the sensor frame with pose."""
    def insert_laser_scan(
        self,
        ranges: ArrayLike,
        angle_min: float,
        angle_increment: float,
        pose: PoseLike,
        range_min: float = 0.0,
        range_max: Optional[float] = None,
    ) -> None:
        """ranges (N,) float32/float64; pose (x, y, theta); readings >= range_max are no-returns."""
    def insert_depth(
        self,
        depth: ArrayLike,
        K: ArrayLike,
        pose: PoseLike,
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
    """An occupancy map; Map(config) is an empty one. Pickles as .occ bytes."""

    def __init__(self, config: Optional[MapConfig] = None) -> None: ...
    @staticmethod
    def from_numpy(
        array: ArrayLike,
        origin: Vec3,
        resolution: float,
        layer: Literal["probability", "logodds"] = "probability",
        config: Optional[MapConfig] = None,
    ) -> Map:
        """The inverse of to_numpy (exact with layer="logodds"); NaN = unknown."""
    @property
    def resolution(self) -> float: ...
    @property
    def dims(self) -> str: ...
    @property
    def config(self) -> MapConfig: ...
    def save(
        self, path: PathLike, slice: Optional[Union[float, str]] = None, log_odds: bool = False
    ) -> list[pathlib.Path]:
        """.occ, .bt, .pgm/.yaml, .npy by extension; returns the paths written."""
    def to_numpy(
        self, layer: Literal["probability", "logodds"] = "probability", slice: Optional[float] = None
    ) -> tuple[npt.NDArray[np.float32], tuple[float, float, float], float]:
        """(array, origin, resolution), as the .npy export; NaN = unknown."""
    def occupancy(self, points: ArrayLike, probability: bool = False) -> Union[npt.NDArray, int, float]:
        """int8 states (UNKNOWN/FREE/OCCUPIED) or probabilities of (N, 3) points; bad rows unknown."""
    def log_odds(self, points: ArrayLike) -> Union[npt.NDArray[np.float64], float]:
        """Log-odds (nats) at points, NaN where unknown."""
    def query(self, point: Vec3) -> dict:
        """state, probability, cell, centre (and center) of one point (as `occmap query --json`)."""
    def cast_ray(
        self, origin: ArrayLike, direction: ArrayLike, max_range: Optional[float] = None, ignore_unknown: bool = True
    ) -> Optional[dict]:
        """One ray: a dict (cell, centre and center, distance, probability) or None. (N, 3) rays: a dict of
        arrays hit, cell, centre (also center), distance, probability, and cells (the cells each walk visited)."""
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

def compare(a: Map, b: Map, exact: bool = False) -> dict:
    """The dict of `occmap compare --json` (`--exact --json` with exact=True)."""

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
    up: Literal["x", "y", "z", "-x", "-y", "-z"] = "z",
    topic: Optional[Union[str, Sequence[str]]] = None,
    fixed_frame: Optional[str] = None,
    pose_topic: Optional[str] = None,
    strict: bool = False,
    clear_no_return: bool = False,
) -> Map:
    """Exactly what `occmap map PATHS...` does with the same flags (a ROS 2
    bag's: topic, fixed_frame, pose_topic, strict)."""
