"""Maps too large for one machine, and many maps, on Dask (dask.distributed).

Both functions run the ``occmap`` command line on the workers, so a worker
needs the ``occmap`` binary (on its PATH, or at ``binary=``) and the inputs
and output folder at the same paths as the client (a shared file system).

``map_tiled`` cuts one map into spatial tiles (``occmap map --tiles``): the
client plans the store (each scan's reach, the tiles, their groups), one
Dask task maps each group of tiles and writes its tiles into the store, and
the client writes the manifest last. A tile is written atomically and the
same whatever worker writes it, so a task that Dask retries after losing
its worker leaves the store exact: byte for byte the single-process store,
whose ``occmap merge`` is byte for byte the untiled map.

``map_many`` makes one map per scan set, one task each.

    from dask.distributed import Client, LocalCluster
    import occmap.dask

    client = Client(LocalCluster(n_workers=2, threads_per_worker=1))
    occmap.dask.map_tiled(["city.toml"], {"resolution": 0.1}, tile_size=25.6,
                          client=client, out="city-tiles")
"""

import json
import os
import shutil
import signal
import subprocess
import time

__all__ = ["map_tiled", "map_many", "cli_flags"]


def _binary(binary):
    found = binary or os.environ.get("OCCMAP_BIN") or shutil.which("occmap")
    if not found:
        raise FileNotFoundError(
            "the occmap command line is not on PATH: pass binary=PATH or set OCCMAP_BIN"
        )
    return str(found)


def cli_flags(config):
    """``occmap map`` flags of a config dict: ``{"resolution": 0.1,
    "policy": "per-ray", "counts": True}`` gives ``--resolution 0.1
    --policy per-ray --counts`` (True: the flag alone; False or None: left out)."""
    flags = []
    for key, value in (config or {}).items():
        flag = "--" + str(key).replace("_", "-")
        if value is True:
            flags.append(flag)
        elif value is False or value is None:
            continue
        else:
            flags.extend([flag, str(value)])
    return flags


class OccmapError(RuntimeError):
    """An occmap run failed: its command, exit status and output."""


def _run(args):
    r = subprocess.run(args, capture_output=True, text=True)
    if r.returncode != 0:
        raise OccmapError(
            "occmap failed (exit %d): %s\n%s%s"
            % (r.returncode, " ".join(args), r.stdout, r.stderr)
        )
    return r.stdout


def _map_group(args, group, kill_marker=None):
    """One Dask task: map group ``group`` of the plan into the store."""
    cmd = list(args) + ["--tile-group", str(group)]
    if kill_marker and not os.path.exists(kill_marker):
        # Tests: the first task to get here starts its run, then its worker
        # dies mid-run (the lost worker Dask must recover from).
        with open(kill_marker, "w") as f:
            f.write(str(os.getpid()))
        subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(0.2)
        os.kill(os.getpid(), signal.SIGKILL)
    _run(cmd)
    return group


def map_tiled(
    inputs,
    config=None,
    tile_size=25.6,
    client=None,
    out=None,
    memory_limit=None,
    group_tiles=None,
    binary=None,
    retries=3,
    _kill_marker=None,
):
    """Maps ``inputs`` (paths) into the tile store ``out`` (a directory),
    one Dask task per group of tiles on ``client``.

    ``config``: map flags as a dict (see :func:`cli_flags`), e.g.
    ``{"resolution": 0.1, "max_range": 30, "backend": "cpu"}``.
    ``memory_limit`` (e.g. ``"2GiB"``) bounds each task's memory;
    ``group_tiles`` caps the tiles per task. Returns the store's manifest
    (a dict). Read the store as one map with ``occmap merge``, or any
    occmap command."""
    if client is None:
        raise ValueError("map_tiled needs a dask.distributed Client (client=...)")
    if out is None:
        raise ValueError("map_tiled needs the store's directory (out=...)")
    exe = _binary(binary)
    out = os.path.abspath(str(out))
    args = [exe, "map"] + [os.path.abspath(str(p)) for p in inputs]
    args += ["--tiles", out, "--tile-size", str(tile_size)] + cli_flags(config)
    if memory_limit is not None:
        args += ["--memory-limit", str(memory_limit)]
    if group_tiles is not None:
        args += ["--group-tiles", str(group_tiles)]
    # The plan first (here), then the groups (there), then the manifest.
    _run(args + ["--tile-plan"])
    with open(os.path.join(out, "plan.json")) as f:
        groups = len(json.load(f)["groups"])
    futures = [
        client.submit(_map_group, args, k, _kill_marker, pure=False, retries=retries)
        for k in range(groups)
    ]
    client.gather(futures)
    _run(args)
    with open(os.path.join(out, "manifest.json")) as f:
        return json.load(f)


def _map_one(args):
    _run(args)
    return args[-1]


def map_many(inputs_list, config=None, client=None, out_dir=None, binary=None, retries=3):
    """One map per scan set: ``inputs_list[i]`` (a path, or a list of
    paths mapped into one map) becomes ``out_dir/map-000i.occ``, one Dask
    task each. Returns the paths written, in order."""
    if client is None:
        raise ValueError("map_many needs a dask.distributed Client (client=...)")
    if out_dir is None:
        raise ValueError("map_many needs an output directory (out_dir=...)")
    exe = _binary(binary)
    out_dir = os.path.abspath(str(out_dir))
    os.makedirs(out_dir, exist_ok=True)
    futures = []
    for i, inputs in enumerate(inputs_list):
        if isinstance(inputs, (str, os.PathLike)):
            inputs = [inputs]
        out = os.path.join(out_dir, "map-%04d.occ" % i)
        args = [exe, "map"] + [os.path.abspath(str(p)) for p in inputs]
        args += cli_flags(config) + ["-o", out]
        futures.append(client.submit(_map_one, args, pure=False, retries=retries))
    return client.gather(futures)
