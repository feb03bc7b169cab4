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

``out`` may also be an fsspec URL (``s3://bucket/city``, ``gs://...``,
``file:///shared/city``; fsspec installed, and the package of its file
system, e.g. s3fs): each task then maps its group into a temporary folder of
its worker and uploads that group's tiles, entries last; the client uploads
the plan first and the manifest last, after checking every tile is there at
its size. The store at the URL is byte for byte the local one. Only the
inputs need a shared path then.

``map_many`` makes one map per scan set, one task each.

    from dask.distributed import Client, LocalCluster
    import occmap.dask

    client = Client(LocalCluster(n_workers=2, threads_per_worker=1))
    occmap.dask.map_tiled(["city.toml"], {"resolution": 0.1}, tile_size=25.6,
                          client=client, out="city-tiles")
"""

import json
import os
import re
import shutil
import signal
import subprocess
import tempfile
import time
import uuid

__all__ = ["map_tiled", "map_many", "cli_flags", "is_url"]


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


def _die_once(cmd, kill_marker):
    """Tests: the first task to get here starts its run, then its worker
    dies mid-run (the lost worker Dask must recover from)."""
    if kill_marker and not os.path.exists(kill_marker):
        with open(kill_marker, "w") as f:
            f.write(str(os.getpid()))
        subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(0.2)
        os.kill(os.getpid(), signal.SIGKILL)


def _map_group(args, group, kill_marker=None):
    """One Dask task: map group ``group`` of the plan into the store."""
    cmd = list(args) + ["--tile-group", str(group)]
    _die_once(cmd, kill_marker)
    _run(cmd)
    return group


def is_url(out):
    """True when ``out`` names a store by URL (``s3://...``, ``file://...``)
    rather than as a path."""
    return re.match(r"^[A-Za-z][A-Za-z0-9+.-]*://", str(out)) is not None


def _filesystem(url, storage_options=None):
    """The fsspec file system of ``url`` and the store's root on it."""
    try:
        import fsspec
    except ImportError as e:
        raise ImportError(
            "out=%r is a URL: a tile store at a URL needs fsspec "
            "(pip install fsspec, and its file system's package, e.g. s3fs for s3://)" % url
        ) from e
    try:
        fs, root = fsspec.core.url_to_fs(url, **(storage_options or {}))
    except (ImportError, ValueError) as e:
        raise ValueError("cannot open the file system of %r: %s" % (url, e)) from e
    if "memory" in _protocols(fs):
        raise ValueError(
            "%r: fsspec's memory:// file system is each process's own, so the "
            "workers' tiles would not reach the client; use a shared one (s3://, file://)" % url
        )
    return fs, root.rstrip("/")


def _protocols(fs):
    p = fs.protocol
    return (p,) if isinstance(p, str) else tuple(p)


def _upload(fs, local, remote):
    """Puts a file whole: object stores put atomically; on a file system it
    is put beside and renamed, so a killed upload leaves no half file."""
    if "file" in _protocols(fs):
        part = "%s.part-%s" % (remote, uuid.uuid4().hex)
        fs.put_file(local, part)
        fs.mv(part, remote)
    else:
        fs.put_file(local, remote)


def _store_cmd(base, store, rest):
    return list(base) + ["--tiles", store] + list(rest)


def _map_group_to_url(base, rest, plan, url, storage_options, group, kill_marker=None):
    """One Dask task of a store at a URL: map group ``group`` into a
    temporary store of this worker, then upload its tiles, then its
    entries (which say the group is done)."""
    fs, root = _filesystem(url, storage_options)
    with tempfile.TemporaryDirectory(prefix="occmap-group-") as tmp:
        with open(os.path.join(tmp, "plan.json"), "wb") as f:
            f.write(plan)
        cmd = _store_cmd(base, tmp, rest) + ["--tile-group", str(group)]
        _die_once(cmd, kill_marker)
        _run(cmd)
        tiles = os.path.join(tmp, "tiles")
        names = sorted(os.listdir(tiles)) if os.path.isdir(tiles) else []
        fs.makedirs(root + "/tiles", exist_ok=True)
        for name in sorted(names, key=lambda n: n.startswith("done_")):
            _upload(fs, os.path.join(tiles, name), root + "/tiles/" + name)
    return group


def _map_tiled_url(base, rest, client, url, storage_options, retries, kill_marker):
    fs, root = _filesystem(url, storage_options)
    try:
        fs.makedirs(root, exist_ok=True)
    except OSError as e:
        raise OSError("cannot write the tile store at %r: %s" % (url, e)) from e
    with tempfile.TemporaryDirectory(prefix="occmap-store-") as tmp:
        local = os.path.join(tmp, "store")
        # The plan first: an earlier run's, if it is this map's (the plan
        # run checks), else a new one.
        remote_plan = root + "/plan.json"
        had_plan = fs.exists(remote_plan)
        if had_plan:
            os.makedirs(local)
            fs.get_file(remote_plan, os.path.join(local, "plan.json"))
        _run(_store_cmd(base, local, rest) + ["--tile-plan"])
        os.makedirs(os.path.join(local, "tiles"), exist_ok=True)
        with open(os.path.join(local, "plan.json"), "rb") as f:
            plan = f.read()
        if not had_plan:
            _upload(fs, os.path.join(local, "plan.json"), remote_plan)
        groups = len(json.loads(plan)["groups"])
        futures = [
            client.submit(_map_group_to_url, base, rest, plan, url, storage_options, k,
                          kill_marker, pure=False, retries=retries)
            for k in range(groups)
        ]
        client.gather(futures)
        # The manifest last, from the groups' entries, once every tile is
        # there at its size.
        for path in fs.glob(root + "/tiles/done_*.json"):
            fs.get_file(path, os.path.join(local, "tiles", path.rsplit("/", 1)[-1]))
        _run(_store_cmd(base, local, rest) + ["--tile-manifest"])
        with open(os.path.join(local, "manifest.json")) as f:
            manifest = json.load(f)
        sizes = {
            i["name"].rsplit("/", 1)[-1]: i["size"]
            for i in fs.ls(root + "/tiles", detail=True)
        }
        for e in manifest["tiles"]:
            name = e["file"].rsplit("/", 1)[-1]
            if e["file"] and sizes.get(name) != e["bytes"]:
                raise OccmapError(
                    "%s/%s: %s bytes at the URL, the tile's entry says %d: not finishing the store"
                    % (url.rstrip("/"), e["file"], sizes.get(name, "no"), e["bytes"])
                )
        _upload(fs, os.path.join(local, "manifest.json"), root + "/manifest.json")
    return manifest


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
    storage_options=None,
    _kill_marker=None,
):
    """Maps ``inputs`` (paths) into the tile store ``out`` (a directory on
    a path every worker shares, or an fsspec URL: see the module's text),
    one Dask task per group of tiles on ``client``.

    ``config``: map flags as a dict (see :func:`cli_flags`), e.g.
    ``{"resolution": 0.1, "max_range": 30, "backend": "cpu"}``.
    ``memory_limit`` (e.g. ``"2GiB"``) bounds each task's memory;
    ``group_tiles`` caps the tiles per task. Returns the store's manifest
    (a dict). Read the store as one map with ``occmap merge``, or any
    occmap command. ``storage_options``: the URL's file system's options
    (fsspec), e.g. ``{"anon": False}``."""
    if client is None:
        raise ValueError("map_tiled needs a dask.distributed Client (client=...)")
    if out is None:
        raise ValueError("map_tiled needs the store's directory (out=...)")
    exe = _binary(binary)
    base = [exe, "map"] + [os.path.abspath(str(p)) for p in inputs]
    rest = ["--tile-size", str(tile_size)] + cli_flags(config)
    if memory_limit is not None:
        rest += ["--memory-limit", str(memory_limit)]
    if group_tiles is not None:
        rest += ["--group-tiles", str(group_tiles)]
    if is_url(out):
        return _map_tiled_url(base, rest, client, str(out), storage_options, retries,
                              _kill_marker)
    out = os.path.abspath(str(out))
    args = _store_cmd(base, out, rest)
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
