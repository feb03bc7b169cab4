//! The `rays` stage: rays from raw lidar ranges and depth images. The CPU
//! twin's rays are today's f64 rays (`to_scan` then `prepare`) to within
//! 1/256 cell; the GPU's rays are the twin's bit for bit; maps made through
//! the stage are the same on both backends.

mod common;

use glam::{DQuat, DVec3};
use occmap::sensor::Measurement;
use occmap::sensor::Pose3;
use occmap::sensor::{DepthImage, Intrinsics, LidarScan, PinholeCamera, SpinningLidar};
use occmap::testing::contract::FixedRay;
use occmap::testing::contract::{stages, RawScan, RayParams};
use occmap::testing::gpu::GpuEngine;
use occmap::testing::raw::{camera_rays, lidar_rays};
use occmap::testing::ray::{prepare, Prepared};
use occmap::testing::stages::rays::{generate, rays};
use occmap::{compare, compare_classes, Backend, Dims, MapConfig, Mapper, Policy, SensorModel};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use std::mem::{offset_of, size_of};
use std::sync::Arc;

fn config(policy: Policy, model: SensorModel) -> MapConfig {
    MapConfig {
        resolution: 0.05,
        dims: Dims::Three,
        policy,
        model,
        min_range: 0.3,
        max_range: 10.0,
        sigma: 0.05,
        ..MapConfig::default()
    }
}

fn lidar() -> SpinningLidar {
    SpinningLidar::uniform(16, 0.4, -0.5, 64, 0.5, 12.0).unwrap()
}

fn camera() -> PinholeCamera {
    let k = Intrinsics {
        fx: 50.0,
        fy: 52.0,
        cx: 31.5,
        cy: 23.5,
    };
    PinholeCamera::new(k, 64, 48, 0.001, Some(7.0)).unwrap()
}

/// Pose `k`: the first ones axis-aligned (beams along the axes), then
/// random, with translations on both sides of the origin.
fn pose(rng: &mut StdRng, k: usize) -> Pose3 {
    let half_pi = std::f64::consts::FRAC_PI_2;
    let rotation = match k {
        0 => DQuat::IDENTITY,
        1 => DQuat::from_rotation_z(half_pi),
        2 => DQuat::from_rotation_x(std::f64::consts::PI),
        _ => DQuat::from_xyzw(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        ),
    };
    let translation = if k == 0 {
        DVec3::ZERO
    } else {
        DVec3::new(
            rng.random_range(-6.0..6.0),
            rng.random_range(-6.0..6.0),
            rng.random_range(-3.0..3.0),
        )
    };
    Pose3 {
        translation,
        rotation,
    }
}

/// Lidar turns whose ranges include no-returns (0, NaN, inf, negative),
/// readings below the lidar's range_min, between the map's min_range and
/// max_range, past the map's max_range and past the lidar's range_max.
fn lidar_scans(seed: u64, n: usize) -> Vec<LidarScan> {
    let mut rng = StdRng::seed_from_u64(seed);
    let l = lidar();
    (0..n)
        .map(|k| {
            let ranges = (0..l.rays_per_scan())
                .map(|_| match rng.random_range(0..20) {
                    0 => 0.0,
                    1 => f64::NAN,
                    2 => f64::INFINITY,
                    3 => -1.0,
                    4 => rng.random_range(0.01..0.49),
                    5 => rng.random_range(12.0..100.0),
                    6 => 1e12,
                    _ => rng.random_range(0.51..11.99),
                })
                .collect();
            LidarScan {
                lidar: l.clone(),
                ranges,
                pose: pose(&mut rng, k),
            }
        })
        .collect()
}

/// Depth images with zeros, depths below min_range, past the camera's
/// range_max (7 m) and the largest raw value.
fn depth_images(seed: u64, n: usize) -> Vec<DepthImage> {
    let mut rng = StdRng::seed_from_u64(seed);
    let c = camera();
    (0..n)
        .map(|k| {
            let depth = (0..c.pixels())
                .map(|_| match rng.random_range(0..20) {
                    0 => 0,
                    1 => u16::MAX,
                    2 => rng.random_range(1..300),
                    3 => rng.random_range(7000..20000),
                    _ => rng.random_range(300..6999),
                })
                .collect();
            DepthImage {
                camera: c,
                depth,
                pose: pose(&mut rng, k),
            }
        })
        .collect()
}

/// Today's rays of a scan: f64 rays, then `prepare` (dropped ones left out).
fn host_rays(rays: &[occmap::Ray], config: &MapConfig) -> Vec<FixedRay> {
    rays.iter()
        .filter_map(|r| match prepare(r, config, 0).unwrap() {
            Prepared::Ray(f) => Some(f),
            Prepared::TooShort => None,
        })
        .collect()
}

/// The twin's rays are the f64 rays: the same readings kept in the same
/// order, the same kind, origin and weights; end points at most one unit
/// (1/256 cell) apart per axis, and nearly all of them equal: both round
/// the end once, and before that the stage's end is off by about 2^-16
/// cell (a lidar: the range's rounding) or a few 2^-16 (a depth: the raw
/// scale's and the pixel ray's length per depth too), so an end lands on
/// the other side of a rounding boundary for 1 in 200 axes or fewer.
fn check_close(twin: &[FixedRay], host: &[FixedRay], what: &str, equal_percent: usize) {
    assert_eq!(twin.len(), host.len(), "{what}: ray counts differ");
    assert!(twin.len() > 500, "{what}: too few rays ({})", twin.len());
    let mut equal = 0;
    let mut hits = 0;
    for (i, (a, b)) in twin.iter().zip(host).enumerate() {
        assert_eq!(a.flags, b.flags, "{what}: ray {i} kind: {a:?} vs {b:?}");
        assert_eq!(a.origin, b.origin, "{what}: ray {i} origin");
        assert_eq!((a.weight, a.fan), (b.weight, b.fan), "{what}: ray {i}");
        let d = (0..3).map(|k| (a.end[k] - b.end[k]).abs()).max().unwrap();
        assert!(
            d <= 1,
            "{what}: ray {i} ends {d} units apart: {a:?} vs {b:?}"
        );
        assert!(
            a.hit_step.abs_diff(b.hit_step) <= 1,
            "{what}: ray {i} hit_step"
        );
        if a.hit_step == b.hit_step {
            assert!(
                a.step_len.abs_diff(b.step_len) <= 1,
                "{what}: ray {i} step_len"
            );
        }
        equal += (a.end == b.end) as usize;
        hits += a.is_hit() as usize;
    }
    assert!(
        equal * 100 >= twin.len() * equal_percent,
        "{what}: only {equal} of {} end points equal",
        twin.len()
    );
    assert!(
        hits > 0 && hits < twin.len(),
        "{what}: hits and misses both"
    );
}

fn lidar_raw(scans: &[LidarScan], config: &MapConfig) -> Vec<RawScan> {
    let sensor = Arc::new(lidar_rays(&lidar()));
    scans
        .iter()
        .map(|s| s.to_raw(sensor.clone(), config).unwrap().unwrap())
        .collect()
}

fn depth_raw(images: &[DepthImage], config: &MapConfig) -> Vec<RawScan> {
    let sensor = Arc::new(camera_rays(&camera()).unwrap());
    images
        .iter()
        .map(|s| s.to_raw(sensor.clone(), config).unwrap().unwrap())
        .collect()
}

#[test]
fn twin_lidar_rays_are_the_f64_rays() {
    for model in [SensorModel::Constant, SensorModel::Gaussian] {
        let policy = if model == SensorModel::Gaussian {
            Policy::PerRay
        } else {
            Policy::PerScan
        };
        let config = config(policy, model);
        let scans = lidar_scans(7, 6);
        for (k, (s, raw)) in scans.iter().zip(lidar_raw(&scans, &config)).enumerate() {
            let (twin, _) = rays(&raw.params, &raw.words, &raw.sensor.dirs);
            let host = host_rays(&s.to_scan().unwrap().rays, &config);
            check_close(&twin, &host, &format!("{model:?} lidar scan {k}"), 99);
        }
    }
}

#[test]
fn twin_depth_rays_are_the_f64_rays() {
    for model in [SensorModel::Constant, SensorModel::Gaussian] {
        let config = config(Policy::PerRay, model);
        let images = depth_images(11, 5);
        for (k, (d, raw)) in images.iter().zip(depth_raw(&images, &config)).enumerate() {
            let (twin, _) = rays(&raw.params, &raw.words, &raw.sensor.dirs);
            let host = host_rays(&d.to_scan().unwrap().rays, &config);
            check_close(&twin, &host, &format!("{model:?} depth image {k}"), 97);
        }
    }
}

/// With ignore_no_return the stage drops what `Measurement::to_scan` drops.
#[test]
fn twin_drops_no_returns_when_asked() {
    let config = MapConfig {
        ignore_no_return: true,
        ..config(Policy::PerScan, SensorModel::Constant)
    };
    let scans = lidar_scans(3, 2);
    for (s, raw) in scans.iter().zip(lidar_raw(&scans, &config)) {
        let (twin, _) = rays(&raw.params, &raw.words, &raw.sensor.dirs);
        let mut scan = s.to_scan().unwrap();
        scan.rays.retain(|r| r.kind == occmap::RayKind::Hit);
        check_close(
            &twin,
            &host_rays(&scan.rays, &config),
            "ignore_no_return",
            99,
        );
    }
}

/// A batch of several scans and parts of scans (per-ray splits a scan by
/// readings): the device writes the twin's rays, in the twin's order.
fn check_gpu_equals_twin(mut raw: Vec<RawScan>, what: &str) {
    // The second scan in two parts, as the mapper parts a large per-ray scan.
    let mut second = raw.remove(1);
    let n = second.params.n_readings;
    let mut tail = second.clone();
    second.params.n_readings = n / 3;
    tail.params.first = n / 3;
    tail.params.n_readings = n - n / 3;
    raw.insert(1, second);
    raw.insert(2, tail);
    for (i, s) in raw.iter_mut().enumerate() {
        s.params.scan = i as u32;
    }
    let mut twin = Vec::new();
    let counts = generate(&raw, &mut twin);
    let mut engine = GpuEngine::new(common::gpu()).unwrap();
    let (gpu, cells) = engine.generate_rays(&raw).unwrap();
    assert_eq!(gpu.len(), twin.len(), "{what}: ray counts");
    assert!(twin.len() > 1000, "{what}: too few rays");
    if let Some(i) = (0..gpu.len()).find(|&i| gpu[i] != twin[i]) {
        panic!("{what}: ray {i}: GPU {:?} vs CPU {:?}", gpu[i], twin[i]);
    }
    assert_eq!(cells, counts.cell_updates, "{what}: cell updates");
    let scans: std::collections::BTreeSet<u32> = gpu.iter().map(|r| r.scan).collect();
    assert_eq!(scans.len(), raw.len(), "{what}: every part has rays");
}

#[test]
fn gpu_lidar_rays_equal_twin_rays() {
    for model in [SensorModel::Constant, SensorModel::Gaussian] {
        let config = config(Policy::PerRay, model);
        let scans = lidar_scans(21, 8);
        check_gpu_equals_twin(lidar_raw(&scans, &config), &format!("lidar {model:?}"));
    }
}

#[test]
fn gpu_depth_rays_equal_twin_rays() {
    for model in [SensorModel::Constant, SensorModel::Gaussian] {
        let config = config(Policy::PerRay, model);
        let images = depth_images(23, 6);
        check_gpu_equals_twin(depth_raw(&images, &config), &format!("depth {model:?}"));
    }
}

/// What went into a map; batches are left out (the CPU engine runs a
/// per-scan map scan by scan, the GPU in batches: the same map).
fn counts(s: &occmap::MapperStats) -> (u64, u64, u64, u64) {
    (s.scans, s.rays, s.dropped, s.cell_updates)
}

enum Input<'a> {
    Lidar(&'a [LidarScan]),
    Depth(&'a [DepthImage]),
}

fn map_raw(config: &MapConfig, input: &Input, gpu: bool) -> (occmap::Map, occmap::MapperStats) {
    let mut m = if gpu {
        Mapper::with_gpu(config.clone(), common::gpu()).unwrap()
    } else {
        Mapper::new(config.clone(), Backend::Cpu).unwrap()
    };
    match input {
        Input::Lidar(s) => s.iter().for_each(|s| m.insert_lidar(s).unwrap()),
        Input::Depth(d) => d.iter().for_each(|d| m.insert_depth(d).unwrap()),
    }
    m.finish().unwrap()
}

/// The f64 way: `to_scan` then `insert_scan`.
fn map_host(config: &MapConfig, input: &Input) -> occmap::Map {
    let mut m = Mapper::new(config.clone(), Backend::Cpu).unwrap();
    let scans: Vec<_> = match input {
        Input::Lidar(s) => s.iter().map(|s| s.to_scan().unwrap()).collect(),
        Input::Depth(d) => d.iter().map(|d| d.to_scan().unwrap()).collect(),
    };
    m.insert_scans(&scans).unwrap();
    m.finish().unwrap().0
}

fn check_maps(config: &MapConfig, input: Input, what: &str) {
    let (cpu, cpu_stats) = map_raw(config, &input, false);
    let (gpu, gpu_stats) = map_raw(config, &input, true);
    let d = compare(&cpu, &gpu);
    assert!(
        d.is_exact(),
        "{what}: {} differ, {} only on CPU, {} only on GPU; e.g. {:?}",
        d.differ,
        d.only_a,
        d.only_b,
        d.examples
    );
    let back = compare(&gpu, &cpu);
    assert!(back.is_exact(), "{what}: GPU vs CPU");
    assert!(d.agree > 5000, "{what}: too few cells ({})", d.agree);
    assert_eq!(counts(&cpu_stats), counts(&gpu_stats), "{what}: stats");
    // Against today's f64 rays: the same counts, nearly the same cells.
    let host = map_host(config, &input);
    let c = compare_classes(&cpu, &host).unwrap();
    assert!(
        c.agreement() > 0.98,
        "{what}: {:.4} of the cells agree by class with the f64 rays' map",
        c.agreement()
    );
}

#[test]
fn lidar_maps_match_across_backends() {
    let scans = lidar_scans(31, 10);
    for (policy, model) in [
        (Policy::PerScan, SensorModel::Constant),
        (Policy::PerRay, SensorModel::Constant),
        (Policy::PerRay, SensorModel::Gaussian),
    ] {
        let config = MapConfig {
            batch_scans: 4,
            ..config(policy, model)
        };
        check_maps(
            &config,
            Input::Lidar(&scans),
            &format!("lidar {policy:?} {model:?}"),
        );
    }
}

#[test]
fn depth_maps_match_across_backends() {
    let images = depth_images(37, 8);
    for policy in [Policy::PerScan, Policy::PerRay] {
        let config = MapConfig {
            batch_scans: 3,
            ..config(policy, SensorModel::Constant)
        };
        check_maps(&config, Input::Depth(&images), &format!("depth {policy:?}"));
    }
}

/// The stats of the stage's path count what the f64 path counts.
#[test]
fn stage_counts_rays_and_drops_as_the_host_does() {
    let config = config(Policy::PerScan, SensorModel::Constant);
    let scans = lidar_scans(41, 3);
    let (_, raw) = map_raw(&config, &Input::Lidar(&scans), false);
    let mut m = Mapper::new(config.clone(), Backend::Cpu).unwrap();
    for s in &scans {
        m.insert_scan(&s.to_scan().unwrap()).unwrap();
    }
    let host = m.finish().unwrap().1;
    assert_eq!(
        (raw.scans, raw.rays, raw.dropped),
        (host.scans, host.rays, host.dropped)
    );
    let (a, b) = (raw.cell_updates as f64, host.cell_updates as f64);
    assert!((a - b).abs() < 1e-3 * b, "cell updates {a} vs {b}");
}

/// A 2D map flattens rays onto layer 0, which the stage does not do: the
/// scans take the f64 way, and the map is that of `insert_scan`.
#[test]
fn two_d_maps_take_the_host_path() {
    let config = MapConfig {
        dims: Dims::Two,
        ..config(Policy::PerScan, SensorModel::Constant)
    };
    let scans = lidar_scans(43, 2);
    assert!(scans[0]
        .to_raw(Arc::new(lidar_rays(&lidar())), &config)
        .unwrap()
        .is_none());
    let (raw, _) = map_raw(&config, &Input::Lidar(&scans), false);
    let host = map_host(&config, &Input::Lidar(&scans));
    assert!(compare(&raw, &host).is_exact());
}

#[test]
fn bad_scans_are_the_errors_of_to_scan() {
    let config = config(Policy::PerScan, SensorModel::Constant);
    let mut s = lidar_scans(47, 1).remove(0);
    s.ranges.pop();
    let mut m = Mapper::new(config.clone(), Backend::Cpu).unwrap();
    let e = m.insert_lidar(&s).unwrap_err().to_string();
    assert_eq!(e, s.to_scan().unwrap_err().to_string());
    assert!(e.contains("ranges, but 16 beams x 64 azimuth steps"), "{e}");
    let mut d = depth_images(47, 1).remove(0);
    d.pose.rotation = DQuat::from_xyzw(f64::NAN, 0.0, 0.0, 1.0);
    let e = m.insert_depth(&d).unwrap_err().to_string();
    assert!(e.contains("not finite"), "{e}");
}

#[test]
fn ray_params_layout_matches() {
    let (name, src) = &stages()[0];
    assert_eq!(*name, "rays");
    let m = naga::front::wgsl::parse_str(src).unwrap();
    let (_, ty) = m
        .types
        .iter()
        .find(|(_, t)| t.name.as_deref() == Some("RayParams"))
        .expect("RayParams in rays.wgsl");
    let naga::TypeInner::Struct { members, span } = &ty.inner else {
        panic!("RayParams is not a struct");
    };
    let wgsl: Vec<(String, u32)> = members
        .iter()
        .map(|m| (m.name.clone().unwrap(), m.offset))
        .collect();
    let rust: Vec<(String, u32)> = [
        ("rot", offset_of!(RayParams, rot)),
        ("origin", offset_of!(RayParams, origin)),
        ("n_readings", offset_of!(RayParams, n_readings)),
        ("kind", offset_of!(RayParams, kind)),
        ("scan", offset_of!(RayParams, scan)),
        ("first", offset_of!(RayParams, first)),
        ("word_offset", offset_of!(RayParams, word_offset)),
        ("group_first", offset_of!(RayParams, group_first)),
        ("sensor_min", offset_of!(RayParams, sensor_min)),
        ("sensor_max", offset_of!(RayParams, sensor_max)),
        ("sensor_far", offset_of!(RayParams, sensor_far)),
        ("depth_mul", offset_of!(RayParams, depth_mul)),
        ("depth_shift", offset_of!(RayParams, depth_shift)),
        ("min_range", offset_of!(RayParams, min_range)),
        ("max_range", offset_of!(RayParams, max_range)),
        ("tail", offset_of!(RayParams, tail)),
        ("flags", offset_of!(RayParams, flags)),
        ("_pad0", offset_of!(RayParams, _pad0)),
        ("_pad1", offset_of!(RayParams, _pad1)),
    ]
    .iter()
    .map(|(n, o)| (n.to_string(), *o as u32))
    .collect();
    assert_eq!(wgsl, rust);
    assert_eq!(*span as usize, size_of::<RayParams>());
}

/// The simulated scenes through the stage: the same map on both backends,
/// and (class by class) the map of today's f64 rays.
#[test]
fn scenes_through_the_stage_map_the_same_on_both_backends() {
    for name in ["room-lidar.toml", "room-depth.toml"] {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("scenes")
            .join(name);
        let scene = occmap::sim::Scene3d::load(&path).unwrap();
        let measurements = scene.simulate().unwrap();
        let lidar: Vec<LidarScan> = measurements
            .iter()
            .filter_map(|m| match m {
                Measurement::Lidar(l) => Some(l.clone()),
                _ => None,
            })
            .collect();
        let depth: Vec<DepthImage> = measurements
            .iter()
            .filter_map(|m| match m {
                Measurement::Depth(d) => Some(d.clone()),
                _ => None,
            })
            .collect();
        let input = if lidar.is_empty() {
            Input::Depth(&depth)
        } else {
            Input::Lidar(&lidar)
        };
        let config = MapConfig::new_3d(0.1);
        check_maps(&config, input, name);
    }
}

/// Binding limits: a small one makes the GPU engine take the twin's rays
/// (the batch's rays would not fit one binding), a larger one keeps the
/// stage's rays on the device while marks run in many groups and the pool
/// in many pages. The map is the CPU's either way.
#[test]
fn stage_rays_under_binding_limits_map_the_same() {
    // 4 scans of 1024 readings: up to 128 KiB of rays per batch; short
    // rays on coarse cells, so the slot arrays stay within 64 KiB.
    let config = MapConfig {
        batch_scans: 4,
        resolution: 0.2,
        max_range: 3.0,
        ..config(Policy::PerScan, SensorModel::Constant)
    };
    let scans = lidar_scans(53, 8);
    let (cpu, _) = map_raw(&config, &Input::Lidar(&scans), false);
    for cap in [64 << 10, 256 << 10] {
        let engine = GpuEngine::new(common::gpu()).unwrap().with_binding_cap(cap);
        let mut m = Mapper::with_engine(config.clone(), Box::new(engine)).unwrap();
        for s in &scans {
            m.insert_lidar(s).unwrap();
        }
        let gpu = m.finish().unwrap().0;
        let d = compare(&cpu, &gpu);
        assert!(d.is_exact() && d.agree > 5000, "cap {cap}: {d:?}");
    }
}

/// A batch of host rays (a point cloud's) and stage rays together: the
/// stage's rays follow the host's on the device, as on the CPU.
#[test]
fn mixed_batches_map_the_same() {
    let config = config(Policy::PerScan, SensorModel::Constant);
    let scans = lidar_scans(59, 4);
    let images = depth_images(61, 2);
    let cloud = occmap::sensor::PointCloud {
        points: (0..2000)
            .map(|i| {
                let a = i as f64 * 0.01;
                DVec3::new(3.0 * a.cos(), 3.0 * a.sin(), 0.2 * (a * 3.0).sin())
            })
            .collect(),
        sensor_origin: DVec3::ZERO,
        translation: DVec3::new(0.5, -0.5, 0.1),
        rotation: DQuat::IDENTITY,
    }
    .to_scan()
    .unwrap();
    let map = |gpu: bool| {
        let mut m = if gpu {
            Mapper::with_gpu(config.clone(), common::gpu()).unwrap()
        } else {
            Mapper::new(config.clone(), Backend::Cpu).unwrap()
        };
        for (s, d) in scans.iter().zip(images.iter().cycle()) {
            m.insert_scan(&cloud).unwrap();
            m.insert_lidar(s).unwrap();
            m.insert_depth(d).unwrap();
        }
        m.finish().unwrap()
    };
    let ((cpu, a), (gpu, b)) = (map(false), map(true));
    let d = compare(&cpu, &gpu);
    assert!(d.is_exact() && d.agree > 5000, "{d:?}");
    assert_eq!(counts(&a), counts(&b));
    assert_eq!(b.batches, 1, "the GPU's batch mixes both kinds");
}

/// Under per-ray a scan of more than MAX_RAYS_PER_RAY_BATCH readings goes
/// in as parts, each part its own batch; both backends map the same, and
/// the counts are the f64 path's.
#[test]
fn large_per_ray_scans_go_in_parts() {
    let config = config(Policy::PerRay, SensorModel::Constant);
    let l = SpinningLidar::uniform(128, 0.3, -0.4, 1100, 0.5, 12.0).unwrap();
    let mut rng = StdRng::seed_from_u64(67);
    let scans: Vec<LidarScan> = (0..2)
        .map(|k| LidarScan {
            lidar: l.clone(),
            ranges: (0..l.rays_per_scan())
                .map(|_| rng.random_range(0.0..14.0))
                .collect(),
            pose: pose(&mut rng, k + 3),
        })
        .collect();
    assert!(l.rays_per_scan() > occmap::engine::fixed::MAX_RAYS_PER_RAY_BATCH);
    let (cpu, a) = map_raw(&config, &Input::Lidar(&scans), false);
    let (gpu, b) = map_raw(&config, &Input::Lidar(&scans), true);
    let d = compare(&cpu, &gpu);
    assert!(d.is_exact() && d.agree > 5000, "{d:?}");
    assert_eq!(a, b);
    assert_eq!(a.batches, 4, "{a:?}");
    let mut m = Mapper::new(config.clone(), Backend::Cpu).unwrap();
    for s in &scans {
        m.insert_scan(&s.to_scan().unwrap()).unwrap();
    }
    let host = m.finish().unwrap().1;
    assert_eq!(
        (a.rays, a.dropped, a.batches),
        (host.rays, host.dropped, host.batches)
    );
}

/// A depth reader's frame (stride 2, a trunc) as a `DepthImage` for the
/// stage: its rays are the reader's cloud's rays (the f64 way), to 1/256
/// cell, the same readings kept.
#[test]
fn depth_frames_as_images_give_the_readers_rays() {
    use occmap::io::depth::{depth_points, DepthOptions};
    // Some depths past max_range: cut misses too.
    let config = MapConfig {
        max_range: 5.0,
        ..config(Policy::PerScan, SensorModel::Constant)
    };
    let (w, h) = (63, 47);
    let k = Intrinsics {
        fx: 55.0,
        fy: 54.0,
        cx: 31.2,
        cy: 22.9,
    };
    let mut rng = StdRng::seed_from_u64(71);
    let raw: Vec<u16> = (0..w * h)
        .map(|_| match rng.random_range(0..10) {
            0 => 0,
            1 => rng.random_range(6000..9000),
            _ => rng.random_range(400..5999),
        })
        .collect();
    let opts = DepthOptions {
        scale: 0.001,
        trunc: Some(6.0),
        stride: 2,
    };
    let mut rng = StdRng::seed_from_u64(73);
    let pose = pose(&mut rng, 5);
    let points = depth_points(w, h, &k, &opts, |u, v| {
        let d = raw[(v * w + u) as usize];
        (d != 0).then_some(d as f64 * opts.scale)
    });
    let cloud = occmap::sensor::PointCloud {
        points,
        sensor_origin: DVec3::ZERO,
        translation: pose.translation,
        rotation: pose.rotation,
    };
    let host = host_rays(&cloud.to_scan().unwrap().rays, &config);
    let image = occmap::sensor::frame_image(k, (w, h), &raw, 0.001, Some(6.0), 2, pose).unwrap();
    assert_eq!((image.camera.width(), image.camera.height()), (32, 24));
    let sensor = Arc::new(camera_rays(&image.camera).unwrap());
    let raw_scan = image.to_raw(sensor, &config).unwrap().unwrap();
    let (twin, _) = rays(&raw_scan.params, &raw_scan.words, &raw_scan.sensor.dirs);
    check_close(&twin, &host, "depth frame", 97);
}
