//! Where the time went, by stage: the CPU engine times its steps, the GPU
//! engine reads timestamp queries where the adapter has them (lavapipe
//! does), and either way the map is the same.

mod common;

use occmap::{compare, Dims, MapConfig, Mapper, Policy};

fn seconds(times: &occmap::MapperTimes, stage: &str) -> f64 {
    times
        .stages
        .iter()
        .find(|t| t.stage == stage)
        .unwrap_or_else(|| panic!("no stage `{stage}` in {:?}", times.stages))
        .seconds
}

#[test]
fn both_engines_time_their_stages() {
    let config = MapConfig {
        dims: Dims::Three,
        resolution: 0.1,
        max_range: 4.0,
        policy: Policy::PerScan,
        ..MapConfig::default()
    };
    let scans = common::random_scans(&config, 3, 20, 2000);
    let mut cpu = Mapper::new(config.clone(), occmap::Backend::Cpu).unwrap();
    cpu.insert_scans(&scans).unwrap();
    cpu.flush().unwrap();
    let t = cpu.times().unwrap();
    for step in ["walks", "bricks", "updates"] {
        assert!(seconds(&t, step) > 0.0, "{step}: {:?}", t.stages);
    }
    // The CPU engine walks a scan while it updates the last one: its steps
    // overlap, on as many threads as the pool has.
    let steps: f64 = t.stages.iter().map(|s| s.seconds).sum();
    let threads = rayon::current_num_threads() as f64;
    assert!(
        steps <= t.engine_seconds * threads * 1.01 + 1e-3,
        "{:?} vs {}",
        t.stages,
        t.engine_seconds
    );

    let ctx = common::gpu();
    let timestamps = ctx
        .device
        .features()
        .contains(wgpu::Features::TIMESTAMP_QUERY);
    let mut gpu = Mapper::with_gpu(config, ctx).unwrap();
    gpu.insert_scans(&scans).unwrap();
    gpu.flush().unwrap();
    let t = gpu.times().unwrap();
    if timestamps {
        for stage in ["bricks", "traverse", "update"] {
            assert!(seconds(&t, stage) > 0.0, "{stage}: {:?}", t.stages);
        }
    } else {
        assert!(t.stages.is_empty(), "{:?}", t.stages);
    }
    let (a, b) = (cpu.finish().unwrap().0, gpu.finish().unwrap().0);
    assert!(compare(&a, &b).is_exact());
}
