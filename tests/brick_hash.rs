//! The brick table's hash, run on the GPU: the WGSL `key_words` and
//! `brick_hash` of `shaders/common.wgsl` against their Rust twins in
//! `occmap::testing::contract`, for many keys (both executors must put every brick in
//! the same table entry, or their maps differ).

mod common;

use occmap::testing::contract::{self, COMMON_WGSL, KEY_BIAS};

/// One invocation per input: `out[2i]` = brick_hash(words[i]) (any u32
/// words) and `out[2i + 1]` = brick_hash(key_words(keys[i])).
const PROBE_WGSL: &str = "
@group(0) @binding(0) var<storage, read> words: array<vec4<u32>>;
@group(0) @binding(1) var<storage, read> keys: array<vec4<i32>>;
@group(0) @binding(2) var<storage, read_write> out: array<u32>;
// common.wgsl's helpers read the stage params; this probe binds none of them.
var<private> params: Params;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if i >= arrayLength(&words) {
        return;
    }
    out[2u * i] = brick_hash(words[i].xyz);
    out[2u * i + 1u] = brick_hash(key_words(keys[i].xyz));
}
";

/// Runs the probe on the test device.
fn gpu_hashes(words: &[[u32; 4]], keys: &[[i32; 4]]) -> Vec<u32> {
    use wgpu::util::DeviceExt;
    let ctx = common::gpu();
    let device = &ctx.device;
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some("brick_hash probe"),
        source: wgpu::ShaderSource::Wgsl(format!("{COMMON_WGSL}\n{PROBE_WGSL}").into()),
    });
    let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: Some("brick_hash probe"),
        layout: None,
        module: &module,
        entry_point: Some("main"),
        compilation_options: Default::default(),
        cache: None,
    });
    let input = |data: &[u8]| {
        device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: None,
            contents: data,
            usage: wgpu::BufferUsages::STORAGE,
        })
    };
    let words_buf = input(bytemuck::cast_slice(words));
    let keys_buf = input(bytemuck::cast_slice(keys));
    let bytes = (words.len() * 2 * 4) as u64;
    let out = device.create_buffer(&wgpu::BufferDescriptor {
        label: None,
        size: bytes,
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
        mapped_at_creation: false,
    });
    let staging = device.create_buffer(&wgpu::BufferDescriptor {
        label: None,
        size: bytes,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: None,
        layout: &pipeline.get_bind_group_layout(0),
        entries: &[
            wgpu::BindGroupEntry {
                binding: 0,
                resource: words_buf.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 1,
                resource: keys_buf.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 2,
                resource: out.as_entire_binding(),
            },
        ],
    });
    let mut enc = device.create_command_encoder(&Default::default());
    {
        let mut pass = enc.begin_compute_pass(&Default::default());
        pass.set_pipeline(&pipeline);
        pass.set_bind_group(0, &bind, &[]);
        pass.dispatch_workgroups(words.len().div_ceil(64) as u32, 1, 1);
    }
    enc.copy_buffer_to_buffer(&out, 0, &staging, 0, bytes);
    ctx.queue.submit([enc.finish()]);
    let slice = staging.slice(..);
    let (tx, rx) = std::sync::mpsc::channel();
    slice.map_async(wgpu::MapMode::Read, move |r| {
        let _ = tx.send(r);
    });
    device.poll(wgpu::PollType::wait_indefinitely()).unwrap();
    rx.recv().unwrap().unwrap();
    let data: Vec<u32> = bytemuck::cast_slice(&slice.get_mapped_range().unwrap()).to_vec();
    ctx.check_errors().unwrap();
    data
}

/// splitmix64, so a failure reproduces.
fn splitmix(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

#[test]
fn wgsl_brick_hash_equals_the_rust_hash_on_many_keys() {
    let mut rng = 0x0cc_u64;
    let mut words: Vec<[u32; 4]> = Vec::new();
    let mut keys: Vec<[i32; 4]> = Vec::new();
    // The edges: zero, all ones, the top bit, the words of the key range's
    // ends; then a neighbourhood of the origin (what maps hash most).
    let edge = [0, 1, u32::MAX, 1 << 31, (1 << 31) - 1, KEY_BIAS as u32];
    for &a in &edge {
        for &b in &edge {
            for &c in &edge {
                words.push([a, b, c, 0]);
            }
        }
    }
    let span = KEY_BIAS - 1;
    for x in -8..8 {
        for y in -8..8 {
            for z in -4..4 {
                keys.push([x, y, z, 0]);
            }
        }
    }
    for k in [[span, span, span], [-span, -span, -span], [span, -span, 0]] {
        keys.push([k[0], k[1], k[2], 0]);
    }
    // Random words and keys (inside the key range: |b| < KEY_BIAS).
    while words.len() < 1 << 15 {
        let v = splitmix(&mut rng);
        words.push([v as u32, (v >> 32) as u32, splitmix(&mut rng) as u32, 0]);
    }
    while keys.len() < words.len() {
        let mut k = || (splitmix(&mut rng) % (2 * span as u64 + 1)) as i32 - span;
        keys.push([k(), k(), k(), 0]);
    }
    let got = gpu_hashes(&words, &keys);
    assert_eq!(got.len(), 2 * words.len());
    let mut distinct = std::collections::HashSet::new();
    for (i, (w, k)) in words.iter().zip(&keys).enumerate() {
        let want = contract::brick_hash([w[0], w[1], w[2]]);
        assert_eq!(got[2 * i], want, "brick_hash({w:?})");
        let want = contract::brick_hash(contract::key_words([k[0], k[1], k[2]]));
        assert_eq!(got[2 * i + 1], want, "brick_hash(key_words({k:?}))");
        distinct.insert(got[2 * i]);
    }
    // A hash that returned a constant would pass the comparison.
    assert!(
        distinct.len() > words.len() * 99 / 100,
        "{}",
        distinct.len()
    );
}

/// The hash's value is pinned: a changed hash changes every table, so it
/// must change on purpose (and on both sides, as the test above checks).
#[test]
fn brick_hash_value_is_pinned() {
    let h = contract::brick_hash(contract::key_words([1, 0, 0]));
    assert_eq!(h, 0x64db_96ca, "CPU hash changed: {h:#x}");
}
