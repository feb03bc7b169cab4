"""ROS 2 bags against an independent implementation: the `rosbags` package
writes bags in both storages (MCAP and SQLite3) and occmap maps each to the
same map as the same points given as PCD files with VIEWPOINT poses (or, for
LaserScan, a CARMEN log); tf interpolation is checked against hand-computed
poses; and `rosbags` and `mcap` read occmap's own bags (simulate, export)
back. occmap is driven through its CLI binary (conftest's `cli`)."""

import json
import math
import struct

import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from conftest import ROOT

TS = get_typestore(Stores.ROS2_HUMBLE)
T = TS.types
STORAGES = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}
T0 = 100 * 10**9  # the first stamp, ns
FLOAT32, FLOAT64 = 7, 8


def stamp(ns):
    return T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)


def header(ns, frame):
    return T["std_msgs/msg/Header"](stamp=stamp(ns), frame_id=frame)


def tf_message(links):
    """links: (parent, child, ns, translation, quaternion xyzw)."""
    V, Q = T["geometry_msgs/msg/Vector3"], T["geometry_msgs/msg/Quaternion"]
    out = []
    for parent, child, ns, t, q in links:
        tr = T["geometry_msgs/msg/Transform"](
            translation=V(x=float(t[0]), y=float(t[1]), z=float(t[2])),
            rotation=Q(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])),
        )
        out.append(
            T["geometry_msgs/msg/TransformStamped"](
                header=header(ns, parent), child_frame_id=child, transform=tr
            )
        )
    return T["tf2_msgs/msg/TFMessage"](transforms=out)


def write_bag(dirpath, storage, messages, encoding="cdr"):
    """messages: (topic, msgtype, ns, message), written in this order."""
    conns = {}
    with Writer(dirpath, version=8, storage_plugin=STORAGES[storage]) as w:
        for topic, msgtype, ns, msg in messages:
            if topic not in conns:
                conns[topic] = w.add_connection(
                    topic, msgtype, typestore=TS, serialization_format=encoding
                )
            w.write(conns[topic], ns, bytes(TS.serialize_cdr(msg, msgtype)))
    return dirpath


def cloud2(ns, frame, points, layout, organized=None, row_pad=0, big=False):
    """A PointCloud2 of `points` (N x 3). layout: point_step and the (offset,
    datatype) of x, y, z; other bytes are padding (filled with 0xAB)."""
    step, coords = layout
    n = len(points)
    width, height = (n, 1) if organized is None else organized
    row_step = width * step + row_pad
    data = bytearray(b"\xab" * (row_step * height))
    end = ">" if big else "<"
    for i, p in enumerate(points):
        r, c = divmod(i, width)
        base = r * row_step + c * step
        for (off, dt), v in zip(coords, p):
            fmt = end + ("f" if dt == FLOAT32 else "d")
            struct.pack_into(fmt, data, base + off, v)
    PF = T["sensor_msgs/msg/PointField"]
    fields = [PF(name=nm, offset=off, datatype=dt, count=1) for nm, (off, dt) in zip("xyz", coords)]
    fields.append(PF(name="intensity", offset=step - 4, datatype=FLOAT32, count=1))
    return T["sensor_msgs/msg/PointCloud2"](
        header=header(ns, frame),
        height=height,
        width=width,
        fields=fields,
        is_bigendian=big,
        point_step=step,
        row_step=row_step,
        data=np.frombuffer(bytes(data), dtype=np.uint8),
        is_dense=False,
    )


def as_stored(points, layout):
    """The coordinates as the cloud holds them (float32 rounded), as float64."""
    _, coords = layout
    out = np.array(points, dtype=np.float64)
    for a, (_, dt) in enumerate(coords):
        if dt == FLOAT32:
            out[:, a] = out[:, a].astype(np.float32).astype(np.float64)
    return out


def write_pcd(path, points, t, q):
    """A binary PCD of float64 x y z with VIEWPOINT t, q (xyzw); NaN points left out."""
    pts = np.asarray(points, dtype="<f8")
    pts = pts[np.isfinite(pts).all(axis=1)]
    vp = " ".join(repr(float(v)) for v in (*t, q[3], q[0], q[1], q[2]))
    head = (
        "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 8 8 8\nTYPE F F F\nCOUNT 1 1 1\n"
        f"WIDTH {len(pts)}\nHEIGHT 1\nVIEWPOINT {vp}\nPOINTS {len(pts)}\nDATA binary\n"
    )
    path.write_bytes(head.encode() + pts.tobytes())
    return path


def yaw_q(yaw):
    return (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))


def random_points(rng, n, scale=4.0):
    p = rng.uniform(-scale, scale, size=(n, 3))
    p[:, 2] = rng.uniform(-1.0, 2.0, size=n)
    return p


# Layouts: (point_step, ((offset, datatype) of x, y, z)); the last 4 bytes of
# each point hold an intensity nobody reads.
F32_PADDED = (20, ((0, FLOAT32), (4, FLOAT32), (8, FLOAT32)))
F64_ODD = (36, ((4, FLOAT64), (12, FLOAT64), (24, FLOAT64)))
F32_ORGANIZED = (16, ((8, FLOAT32), (0, FLOAT32), (4, FLOAT32)))

POSES = [
    ((0.5, -0.25, 0.75), yaw_q(0.3)),
    ((1.5, 0.5, 0.8), (0.1, -0.05, 0.6, 0.79)),
    ((-0.75, 1.0, 1.0), yaw_q(-2.0)),
]


def map_args(out):
    return ["--backend", "cpu", "--resolution", "0.1", "--max-range", "20", "-o", out]


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_pointcloud2_maps_as_the_same_points_as_pcd(cli, exact, tmp_path, storage):
    rng = np.random.default_rng(7)
    clouds = [
        (F32_PADDED, random_points(rng, 300), None, 0, False),
        (F64_ODD, random_points(rng, 250), None, 0, True),
        (F32_ORGANIZED, random_points(rng, 240), (40, 6), 8, False),
    ]
    # Some no-returns (NaN) in the organized cloud.
    clouds[2][1][[3, 50, 77]] = np.nan
    msgs, pcds = [], []
    for k, ((layout, pts, org, pad, big), (t, q)) in enumerate(zip(clouds, POSES)):
        ns = T0 + k * 10**8
        msgs.append(("/tf", "tf2_msgs/msg/TFMessage", ns, tf_message([("map", "lidar", ns, t, q)])))
        msgs.append(
            ("/points", "sensor_msgs/msg/PointCloud2", ns, cloud2(ns, "lidar", pts, layout, org, pad, big))
        )
        pcds.append(write_pcd(tmp_path / f"c{k}.pcd", as_stored(pts, layout), t, q))
    bag = write_bag(tmp_path / "bag", storage, msgs)
    cli("map", *pcds, *map_args(tmp_path / "pcd.occ"))
    # The directory, and the storage file in it, both read as the bag.
    cli("map", bag, "--topic", "/points", "--fixed-frame", "map", *map_args(tmp_path / "bag.occ"))
    exact(tmp_path / "bag.occ", tmp_path / "pcd.occ")
    (storage_file,) = [p for p in bag.iterdir() if p.suffix in (".mcap", ".db3")]
    cli("map", storage_file, "--topic", "/points", *map_args(tmp_path / "file.occ"))
    exact(tmp_path / "file.occ", tmp_path / "pcd.occ")


def carmen_line(scan, pose):
    angle_min, inc, rmax, ranges = scan
    n = len(ranges)
    fov = inc * (n - 1)
    rs = " ".join(repr(float(r)) for r in ranges)
    x, y, th = pose
    return (
        f"ROBOTLASER1 0 {angle_min!r} {fov!r} {inc!r} {rmax!r} 0 0 {n} {rs} 0 "
        f"{x!r} {y!r} {th!r} {x!r} {y!r} {th!r} 0 0 0 0 0 1.0 test 1.0\n"
    )


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_laserscan_maps_as_the_same_scan_in_carmen(cli, exact, tmp_path, storage):
    rng = np.random.default_rng(3)
    f32 = lambda v: float(np.float32(v))  # noqa: E731
    angle_min, inc, rmin, rmax = f32(-1.5), f32(0.02), f32(0.3), f32(8.0)
    # (position, quaternion, heading): headings exact in both (0 and pi).
    poses = [((1.0, 2.0, 0.3), (0.0, 0.0, 0.0, 1.0), 0.0), ((-2.5, 0.5, 0.3), (0.0, 0.0, 1.0, 0.0), math.pi)]
    msgs, lines = [], [f"# occmap range_min {rmin!r}\n"]
    for k, (t, q, heading) in enumerate(poses):
        ns = T0 + k * 10**8
        ranges = rng.uniform(0.5, 7.5, size=150).astype(np.float32)
        ranges[[5, 6, 40]] = np.inf  # no return: clears to range_max
        ranges[[10, 90]] = 0.1  # below range_min: dropped
        ranges[[20]] = 9.5  # past range_max: clears free space only
        msg = T["sensor_msgs/msg/LaserScan"](
            header=header(ns, "laser"),
            angle_min=angle_min,
            angle_max=angle_min + inc * 149,
            angle_increment=inc,
            time_increment=0.0,
            scan_time=0.0,
            range_min=rmin,
            range_max=rmax,
            ranges=ranges,
            intensities=np.zeros(0, dtype=np.float32),
        )
        msgs.append(("/tf", "tf2_msgs/msg/TFMessage", ns, tf_message([("odom", "laser", ns, t, q)])))
        msgs.append(("/scan", "sensor_msgs/msg/LaserScan", ns, msg))
        carmen = [rmax if math.isinf(r) else float(r) for r in ranges]
        lines.append(carmen_line((angle_min, inc, rmax, carmen), (t[0], t[1], heading)))
    bag = write_bag(tmp_path / "bag", storage, msgs)
    (tmp_path / "scans.log").write_text("".join(lines))
    cli("map", tmp_path / "scans.log", "--clear-no-return", *map_args(tmp_path / "carmen.occ"))
    cli("map", bag, "--topic", "/scan", *map_args(tmp_path / "bag.occ"))
    info = json.loads(cli("info", tmp_path / "bag.occ", "--json").stdout)
    assert info["dims"] == "2d", info  # a LaserScan bag makes a 2D map
    exact(tmp_path / "bag.occ", tmp_path / "carmen.occ")


def camera_info(ns, frame, w, h, fx, fy, cx, cy):
    return T["sensor_msgs/msg/CameraInfo"](
        header=header(ns, frame),
        height=h,
        width=w,
        distortion_model="plumb_bob",
        d=np.zeros(5),
        k=np.array([fx, 0, cx, 0, fy, cy, 0, 0, 1], dtype=np.float64),
        r=np.eye(3).ravel(),
        p=np.array([fx, 0, cx, 0, 0, fy, cy, 0, 0, 0, 1, 0], dtype=np.float64),
        binning_x=0,
        binning_y=0,
        roi=T["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0, do_rectify=False),
    )


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
@pytest.mark.parametrize("encoding", ["16UC1", "32FC1"])
def test_depth_image_maps_as_its_backprojected_points(cli, exact, tmp_path, storage, encoding):
    rng = np.random.default_rng(11)
    w, h, fx, fy, cx, cy = 32, 24, 30.0, 31.0, 15.5, 11.25
    msgs, pcds = [], []
    for k, (t, q) in enumerate(POSES[:2]):
        ns = T0 + k * 10**8
        if encoding == "16UC1":
            raw = rng.integers(500, 6000, size=(h, w)).astype(np.uint16)
            raw[0, :5] = 0  # no reading
            z = raw.astype(np.float64) * 0.001
            data = raw.astype("<u2").tobytes()
            step = 2 * w
        else:
            raw = rng.uniform(0.5, 6.0, size=(h, w)).astype(np.float32)
            raw[1, :4] = np.nan
            raw[2, 3] = 0.0
            z = raw.astype(np.float64)
            data = raw.astype("<f4").tobytes()
            step = 4 * w
        img = T["sensor_msgs/msg/Image"](
            header=header(ns, "camera_optical"),
            height=h,
            width=w,
            encoding=encoding,
            is_bigendian=0,
            step=step,
            data=np.frombuffer(data, dtype=np.uint8),
        )
        msgs.append(("/tf", "tf2_msgs/msg/TFMessage", ns, tf_message([("map", "camera_optical", ns, t, q)])))
        msgs.append(("/cam/depth/camera_info", "sensor_msgs/msg/CameraInfo", ns, camera_info(ns, "camera_optical", w, h, fx, fy, cx, cy)))
        msgs.append(("/cam/depth/image", "sensor_msgs/msg/Image", ns, img))
        pts = []
        for v in range(h):
            for u in range(w):
                d = z[v, u]
                if np.isfinite(d) and d > 0:
                    pts.append(((u - cx) * d / fx, (v - cy) * d / fy, d))
        pcds.append(write_pcd(tmp_path / f"d{k}.pcd", pts, t, q))
    bag = write_bag(tmp_path / "bag", storage, msgs)
    cli("map", *pcds, *map_args(tmp_path / "pcd.occ"))
    cli("map", bag, "--topic", "/cam/depth/image", *map_args(tmp_path / "bag.occ"))
    exact(tmp_path / "bag.occ", tmp_path / "pcd.occ")


# --- tf, checked by hand ------------------------------------------------------

V_BASE = np.array([0.4, -0.15, 0.0])  # odom → base_link moves at this velocity (m/s)
W_BASE = 0.25  # and turns at this rate (rad/s) about z
MOUNT_T = np.array([0.2, 0.05, 0.6])
MOUNT_Q = (0.0, math.sin(0.1), 0.0, math.cos(0.1))  # pitched by 0.2 rad


def quat_mul(a, b):
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    )


def quat_rot(q, v):
    x, y, z, w = q
    r = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )
    return r @ np.asarray(v, dtype=np.float64)


def sensor_pose(s):
    """lidar in odom at s seconds after T0: odom → base_link (exact motion) → lidar."""
    qb = yaw_q(W_BASE * s)
    tb = V_BASE * s
    return tb + quat_rot(qb, MOUNT_T), quat_mul(qb, MOUNT_Q)


def tf_bag(tmp_path, storage, cloud_times, rng):
    msgs = [("/tf_static", "tf2_msgs/msg/TFMessage", T0, tf_message([("base_link", "lidar", T0, MOUNT_T, MOUNT_Q)]))]
    events = []
    for k in range(21):  # odom → base_link at 10 Hz over 2 s
        ns = T0 + k * 10**8
        s = k * 0.1
        events.append((ns, 0, ("/tf", "tf2_msgs/msg/TFMessage", ns, tf_message([("odom", "base_link", ns, V_BASE * s, yaw_q(W_BASE * s))]))))
    clouds = []
    for i, ns in enumerate(cloud_times):
        pts = random_points(rng, 200)
        clouds.append((ns, pts))
        events.append((ns, 1, ("/points", "sensor_msgs/msg/PointCloud2", ns, cloud2(ns, "lidar", pts, F32_PADDED))))
    msgs += [e[2] for e in sorted(events, key=lambda e: (e[0], e[1]))]
    return write_bag(tmp_path / "bag", storage, msgs), clouds


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_tf_interpolation_equals_hand_computed_poses(cli, exact, tmp_path, storage):
    rng = np.random.default_rng(5)
    # Clouds at 10 Hz, half a period after each tf; the first and last two are
    # outside tf's range (before 0 s, after 2 s).
    times = [T0 + 5 * 10**7 + k * 10**8 for k in range(-1, 21)]
    bag, clouds = tf_bag(tmp_path, storage, times, rng)
    rows = json.loads(cli("bag", "poses", bag, "--topic", "/points", "--fixed-frame", "odom", "--json").stdout)
    assert len(rows) == len(times)
    inside = []
    for row, (ns, pts) in zip(rows, clouds):
        s = (ns - T0) * 1e-9
        assert row["stamp_ns"] == ns and row["frame"] == "lidar" and row["fixed_frame"] == "odom"
        if not 0.0 <= s <= 2.0:
            assert "skipped" in row and "odom → base_link" in row["skipped"], row
            continue
        t, q = sensor_pose(s)
        got_t = np.array(row["translation"])
        got_q = np.array(row["rotation_xyzw"])
        assert np.abs(got_t - t).max() <= 1e-9, (s, got_t, t)
        dot = min(1.0, abs(float(np.dot(got_q, q))))
        assert 2 * math.acos(dot) <= 1e-9 or np.abs(np.abs(got_q) - np.abs(q)).max() <= 1e-12, (s, got_q, q)
        inside.append((ns, pts, t, q))
    assert len(inside) == 20
    pcds = [write_pcd(tmp_path / f"c{i:02}.pcd", as_stored(p, F32_PADDED), t, q) for i, (_, p, t, q) in enumerate(inside)]
    cli("map", *pcds, *map_args(tmp_path / "exact.occ"))
    p = cli("map", bag, "--topic", "/points", "--fixed-frame", "odom", *map_args(tmp_path / "bag.occ"))
    assert "skipped 2 messages with no transform at their stamp" in p.stderr, p.stderr
    exact(tmp_path / "bag.occ", tmp_path / "exact.occ")
    # --strict: the run stops, naming the frames and the gap; no map is written.
    out = tmp_path / "strict.occ"
    p = cli("map", bag, "--topic", "/points", "--fixed-frame", "odom", "--strict", *map_args(out), check=False)
    assert p.returncode == 2, p.stderr
    assert "odom → base_link" in p.stderr and "before its start" in p.stderr and "0.050000000 s" in p.stderr, p.stderr
    assert "/points" in p.stderr and "message index 0" in p.stderr
    assert not out.exists()


def test_bag_info_lists_topics_counts_time_and_the_tf_tree(cli, tmp_path):
    times = [T0 + 5 * 10**7 + k * 10**8 for k in range(5)]
    bag, _ = tf_bag(tmp_path, "mcap", times, np.random.default_rng(1))
    d = json.loads(cli("bag", "info", bag, "--json").stdout)
    topics = {t["name"]: t for t in d["topics"]}
    assert topics["/points"]["type"] == "sensor_msgs/msg/PointCloud2" and topics["/points"]["count"] == 5
    assert topics["/tf"]["count"] == 21 and topics["/tf_static"]["count"] == 1
    assert d["start_ns"] == T0 and d["end_ns"] == T0 + 20 * 10**8
    frames = {f["frame"]: f for f in d["tf"]}
    assert frames["lidar"]["parent"] == "base_link" and frames["lidar"]["static"]
    assert frames["base_link"]["parent"] == "odom" and not frames["base_link"]["static"]
    assert frames["odom"]["parent"] is None
    text = cli("bag", "info", bag).stdout
    assert "/points" in text and "lidar (static)" in text
    # A topic that is not there: the error lists those that are.
    p = cli("map", bag, "--topic", "/nope", "-o", tmp_path / "x.occ", check=False)
    assert p.returncode == 2 and "/nope" in p.stderr and "/points (sensor_msgs/msg/PointCloud2)" in p.stderr


def test_an_unknown_encoding_is_refused(cli, tmp_path):
    ns = T0
    msgs = [
        ("/tf", "tf2_msgs/msg/TFMessage", ns, tf_message([("map", "lidar", ns, (0, 0, 0), (0, 0, 0, 1))])),
        ("/points", "sensor_msgs/msg/PointCloud2", ns, cloud2(ns, "lidar", random_points(np.random.default_rng(0), 10), F32_PADDED)),
    ]
    conns = {}
    with Writer(tmp_path / "bag", version=8, storage_plugin=StoragePlugin.MCAP) as w:
        for topic, msgtype, t, msg in msgs:
            fmt = "cdr" if topic == "/tf" else "json"
            conns[topic] = w.add_connection(topic, msgtype, typestore=TS, serialization_format=fmt)
            w.write(conns[topic], t, bytes(TS.serialize_cdr(msg, msgtype)))
    p = cli("map", tmp_path / "bag", "--topic", "/points", "-o", tmp_path / "x.occ", check=False)
    assert p.returncode == 2, p.stderr
    assert "/points" in p.stderr and "message index 0" in p.stderr and "message_encoding" in p.stderr
    assert not (tmp_path / "x.occ").exists()


# --- occmap's bags read back ----------------------------------------------------


def read_back(path):
    """Every message of a bag as (topic, msgtype, log ns, message), by rosbags."""
    with AnyReader([path], default_typestore=TS) as r:
        return [(c.topic, c.msgtype, t, r.deserialize(raw, c.msgtype)) for c, t, raw in r.messages()]


def test_simulated_bag_reads_back_and_maps_as_the_scene(cli, tmp_path):
    scene = ROOT / "scenes" / "room-lidar.toml"
    bag = tmp_path / "run.mcap"
    cli("simulate", scene, "-o", bag)
    msgs = read_back(bag)
    clouds = [m for m in msgs if m[0] == "/points"]
    tfs = [m for m in msgs if m[0] == "/tf"]
    static = [m for m in msgs if m[0] == "/tf_static"]
    assert clouds and len(tfs) == len(clouds) and len(static) == 1
    for k, (_, ty, t, m) in enumerate(clouds):
        assert ty == "sensor_msgs/msg/PointCloud2"
        ns = T0 + k * 10**8
        assert t == ns and m.header.stamp.sec * 10**9 + m.header.stamp.nanosec == ns
        assert m.header.frame_id == "lidar"
        assert [f.name for f in m.fields] == ["x", "y", "z"] and m.point_step == 12
        assert len(m.data) == m.width * m.height * 12
    tf0 = tfs[0][3].transforms[0]
    assert (tf0.header.frame_id, tf0.child_frame_id) == ("odom", "base_link")
    s0 = static[0][3].transforms[0]
    assert (s0.header.frame_id, s0.child_frame_id) == ("base_link", "lidar")
    # The mcap package reads it too (its own reader, not rosbags').
    from mcap.reader import make_reader

    with open(bag, "rb") as f:
        summary = make_reader(f).get_summary()
    counts = {summary.channels[c].topic: n for c, n in summary.statistics.channel_message_counts.items()}
    assert counts["/points"] == len(clouds)
    assert {s.name for s in summary.schemas.values()} >= {"sensor_msgs/msg/PointCloud2", "tf2_msgs/msg/TFMessage"}
    # Mapped, the bag gives the scene's map (float32 points: by class).
    args = ["--backend", "cpu", "--resolution", "0.1"]
    cli("map", scene, *args, "-o", tmp_path / "scene.occ")
    cli("map", bag, *args, "-o", tmp_path / "bag.occ")
    d = json.loads(cli("compare", tmp_path / "scene.occ", tmp_path / "bag.occ", "--json", check=False).stdout)
    assert d["agreement"] >= 0.999, d


def test_simulated_laser_and_depth_bags_map_as_their_scenes(cli, tmp_path):
    for name, topic in [("floor.toml", "/scan"), ("room-depth.toml", "/camera/depth/image")]:
        scene = ROOT / "scenes" / name
        bag = tmp_path / f"{name}.mcap"
        cli("simulate", scene, "-o", bag)
        types = {m[0]: m[1] for m in read_back(bag)}
        assert topic in types
        args = ["--backend", "cpu"]
        cli("map", scene, *args, "-o", tmp_path / "scene.occ")
        cli("map", bag, *args, "-o", tmp_path / "bag.occ")
        d = json.loads(cli("compare", tmp_path / "scene.occ", tmp_path / "bag.occ", "--json", check=False).stdout)
        assert d["agreement"] >= 0.999, (name, d)


def test_exported_maps_read_back_as_ros_messages(cli, tmp_path):
    # A 3D map: its Octomap holds the .bt's tree bytes; a layer as a grid.
    cli("map", ROOT / "scenes" / "room-lidar.toml", "--backend", "cpu", "--resolution", "0.1", "-o", tmp_path / "m3.occ", "--bt", tmp_path / "m3.bt")
    cli("export", tmp_path / "m3.occ", tmp_path / "m3.mcap", "--slice", "z=1.0")
    msgs = read_back(tmp_path / "m3.mcap")
    by = {m[0]: m for m in msgs}
    assert len(msgs) == 2 and set(by) == {"/map", "/octomap"}
    _, ty, _, octo = by["/octomap"]
    assert ty == "octomap_msgs/msg/Octomap" and octo.binary and octo.id == "OcTree"
    assert octo.header.frame_id == "map" and octo.resolution == 0.1
    bt = (tmp_path / "m3.bt").read_bytes()
    assert bytes(octo.data.astype(np.uint8)) == bt[bt.index(b"data\n") + 5 :]
    _, ty, _, grid = by["/map"]
    assert ty == "nav_msgs/msg/OccupancyGrid" and grid.header.frame_id == "map"
    assert len(grid.data) == grid.info.width * grid.info.height
    assert set(np.unique(grid.data)) <= {-1, 0, 100} and (grid.data == 100).any()
    # A 2D map: the grid is the map_server picture, upright.
    cli("map", ROOT / "scenes" / "small.toml", "--backend", "cpu", "-o", tmp_path / "m2.occ")
    cli("export", tmp_path / "m2.occ", tmp_path / "m2.mcap")
    cli("export", tmp_path / "m2.occ", tmp_path / "m2.pgm")
    (_, ty, _, grid), = read_back(tmp_path / "m2.mcap")
    assert ty == "nav_msgs/msg/OccupancyGrid"
    pgm = (tmp_path / "m2.pgm").read_bytes()
    w, h = grid.info.width, grid.info.height
    pixels = np.frombuffer(pgm[-w * h :], dtype=np.uint8).reshape(h, w)[::-1]
    want = np.where(pixels == 0, 100, np.where(pixels == 254, 0, -1))
    assert (grid.data.reshape(h, w) == want).all()
    assert grid.info.resolution == np.float32(0.05)


def odometry(ns, parent, child, t, q):
    V, P, Q = T["geometry_msgs/msg/Vector3"], T["geometry_msgs/msg/Point"], T["geometry_msgs/msg/Quaternion"]
    pose = T["geometry_msgs/msg/Pose"](
        position=P(x=float(t[0]), y=float(t[1]), z=float(t[2])),
        orientation=Q(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])),
    )
    zero = V(x=0.0, y=0.0, z=0.0)
    return T["nav_msgs/msg/Odometry"](
        header=header(ns, parent),
        child_frame_id=child,
        pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
        twist=T["geometry_msgs/msg/TwistWithCovariance"](
            twist=T["geometry_msgs/msg/Twist"](linear=zero, angular=zero), covariance=np.zeros(36)
        ),
    ), pose


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_pose_topics_place_clouds_as_tf_does(cli, exact, tmp_path, storage):
    rng = np.random.default_rng(9)
    clouds = [random_points(rng, 200) for _ in POSES]
    static = ("/tf_static", "tf2_msgs/msg/TFMessage", T0, tf_message([("base_link", "lidar", T0, MOUNT_T, MOUNT_Q)]))
    via_tf, via_odom, via_pose, pcds = [static], [static], [], []
    for k, ((t, q), pts) in enumerate(zip(POSES, clouds)):
        ns = T0 + k * 10**8
        cloud = ("/points", "sensor_msgs/msg/PointCloud2", ns, cloud2(ns, "lidar", pts, F32_PADDED))
        odom, pose = odometry(ns, "odom", "base_link", t, q)
        via_tf += [("/tf", "tf2_msgs/msg/TFMessage", ns, tf_message([("odom", "base_link", ns, t, q)])), cloud]
        via_odom += [("/odom", "nav_msgs/msg/Odometry", ns, odom), cloud]
        stamped = T["geometry_msgs/msg/PoseStamped"](header=header(ns, "map"), pose=pose)
        via_pose += [("/pose", "geometry_msgs/msg/PoseStamped", ns, stamped), cloud]
        pcds.append(write_pcd(tmp_path / f"c{k}.pcd", as_stored(pts, F32_PADDED), t, q))
    a = write_bag(tmp_path / "tf", storage, via_tf)
    b = write_bag(tmp_path / "odom", storage, via_odom)
    c = write_bag(tmp_path / "pose", storage, via_pose)
    cli("map", a, "--topic", "/points", *map_args(tmp_path / "tf.occ"))
    cli("map", b, "--topic", "/points", "--pose-topic", "/odom", *map_args(tmp_path / "odom.occ"))
    exact(tmp_path / "odom.occ", tmp_path / "tf.occ")
    # PoseStamped: the pose of the clouds' frame itself, in the topic's frame.
    cli("map", c, "--topic", "/points", "--pose-topic", "/pose", *map_args(tmp_path / "pose.occ"))
    cli("map", *pcds, *map_args(tmp_path / "pcd.occ"))
    exact(tmp_path / "pose.occ", tmp_path / "pcd.occ")
    # From Python, map_files takes the same bag options as the CLI.
    import occmap

    config = occmap.MapConfig(resolution=0.1, max_range=20.0)
    occmap.map_files([a], config, "cpu", topic="/points").save(tmp_path / "py-tf.occ")
    exact(tmp_path / "py-tf.occ", tmp_path / "tf.occ")
    occmap.map_files([b], config, "cpu", topic=["/points"], pose_topic="/odom").save(tmp_path / "py-odom.occ")
    exact(tmp_path / "py-odom.occ", tmp_path / "tf.occ")
    with pytest.raises(Exception, match="/nope"):
        occmap.map_files([a], config, "cpu", topic="/nope")
    # A pose topic of another type is refused.
    p = cli("map", a, "--topic", "/points", "--pose-topic", "/tf", "-o", tmp_path / "x.occ", check=False)
    assert p.returncode == 2 and "--pose-topic" in p.stderr, p.stderr
