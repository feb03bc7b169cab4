//! Finding an adapter and opening a device, headless.

use crate::engine::contract;
use crate::error::{Error, Result};
use std::sync::{Arc, Mutex};

/// What to tell someone whose machine has no Vulkan driver.
pub const LAVAPIPE_HINT: &str = "no GPU adapter found. occmap's GPU path needs a Vulkan driver; \
on a machine without a GPU install Mesa's software rasteriser lavapipe: \
`sudo apt-get install -y mesa-vulkan-drivers libvulkan1` (Debian/Ubuntu), \
or run with `--backend cpu`";

/// Test hook: `OCCMAP_GPU_FAULT` forces a GPU fault so that its path can be
/// tested on any machine (lavapipe included). Each fault is a real one, not
/// a made-up error:
/// - `create`: the device is asked for a limit no adapter has, so device
///   creation fails;
/// - `lost`: the device is destroyed once made, so it is lost;
/// - `oom`: the device gets 256-byte buffers, so the map's buffers cannot
///   be allocated;
/// - `validation`: an invalid copy is submitted, so wgpu reports a
///   validation error.
///
/// It also makes `--backend auto` treat software adapters as hardware, so
/// that its fallback to the CPU can be seen.
pub const FAULT_VAR: &str = "OCCMAP_GPU_FAULT";

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Fault {
    Create,
    Lost,
    Oom,
    Validation,
}

/// Fails on an `OCCMAP_GPU_FAULT` that names no fault (the CLI checks it
/// first, so that `--backend auto` does not take it for a GPU failure).
pub fn check_fault_var() -> Result<()> {
    fault().map(|_| ())
}

fn fault() -> Result<Option<Fault>> {
    match std::env::var(FAULT_VAR).as_deref() {
        Err(_) | Ok("") => Ok(None),
        Ok("create") => Ok(Some(Fault::Create)),
        Ok("lost") => Ok(Some(Fault::Lost)),
        Ok("oom") => Ok(Some(Fault::Oom)),
        Ok("validation") => Ok(Some(Fault::Validation)),
        Ok(other) => Err(Error::Config {
            field: FAULT_VAR,
            reason: format!("unknown fault `{other}` (create, lost, oom or validation)"),
        }),
    }
}

/// One adapter as `occmap info --gpu` reports it.
#[derive(Clone, Debug, serde::Serialize)]
pub struct AdapterReport {
    /// The adapter's name.
    pub name: String,
    /// Its graphics API (Vulkan).
    pub backend: String,
    /// Discrete, integrated, virtual or CPU (software).
    pub device_type: String,
    /// The driver and its version.
    pub driver: String,
    /// Largest storage buffer binding (bytes).
    pub max_storage_buffer_binding_size: u64,
    /// Largest buffer (bytes).
    pub max_buffer_size: u64,
    /// Most workgroups per dispatch dimension.
    pub max_compute_workgroups_per_dimension: u32,
    /// Most invocations per workgroup.
    pub max_compute_invocations_per_workgroup: u32,
}

fn instance() -> wgpu::Instance {
    // Vulkan unless WGPU_BACKEND says otherwise (the default set would also
    // start GL/EGL and log errors on headless machines).
    let desc = wgpu::InstanceDescriptor {
        backends: wgpu::Backends::VULKAN,
        ..wgpu::InstanceDescriptor::new_without_display_handle()
    }
    .with_env();
    wgpu::Instance::new(desc)
}

fn backends() -> wgpu::Backends {
    wgpu::Backends::VULKAN.with_env()
}

fn report(a: &wgpu::Adapter) -> AdapterReport {
    let info = a.get_info();
    let limits = a.limits();
    AdapterReport {
        name: info.name,
        backend: format!("{:?}", info.backend),
        device_type: format!("{:?}", info.device_type),
        driver: format!("{} {}", info.driver, info.driver_info)
            .trim()
            .to_string(),
        max_storage_buffer_binding_size: limits.max_storage_buffer_binding_size,
        max_buffer_size: limits.max_buffer_size,
        max_compute_workgroups_per_dimension: limits.max_compute_workgroups_per_dimension,
        max_compute_invocations_per_workgroup: limits.max_compute_invocations_per_workgroup,
    }
}

/// Every adapter the instance sees.
pub fn adapters() -> Vec<AdapterReport> {
    let inst = instance();
    pollster::block_on(inst.enumerate_adapters(backends()))
        .iter()
        .map(report)
        .collect()
}

/// Whether this machine may have a hardware GPU. On Linux every GPU driver
/// (Mesa's, NVIDIA's, WSL's) opens a device node, so without one `auto`
/// need not start Vulkan, which loads every driver (lavapipe's LLVM
/// included) and held the first batch back by a tenth of a second.
fn may_have_hardware_gpu() -> bool {
    if !cfg!(target_os = "linux") {
        return true;
    }
    let dri = std::fs::read_dir("/dev/dri").is_ok_and(|mut d| d.next().is_some());
    dri || ["/dev/nvidiactl", "/dev/nvidia0", "/dev/dxg"]
        .iter()
        .any(|p| std::path::Path::new(p).exists())
}

/// Preference order: discrete, integrated, virtual, other, CPU (software).
fn rank(t: wgpu::DeviceType) -> u8 {
    match t {
        wgpu::DeviceType::DiscreteGpu => 0,
        wgpu::DeviceType::IntegratedGpu => 1,
        wgpu::DeviceType::VirtualGpu => 2,
        wgpu::DeviceType::Other => 3,
        wgpu::DeviceType::Cpu => 4,
    }
}

/// A device with the stage pipelines built.
pub struct GpuContext {
    /// The wgpu device (tests build their own probes on it).
    pub device: wgpu::Device,
    /// Its queue.
    pub queue: wgpu::Queue,
    /// The adapter it was opened on.
    pub info: wgpu::AdapterInfo,
    /// The limits the device was opened with.
    pub limits: wgpu::Limits,
    pub(crate) bricks: wgpu::ComputePipeline,
    /// `traverse` per policy ([`GpuContext::traverse`]).
    traverse: [wgpu::ComputePipeline; 2],
    pub(crate) update: wgpu::ComputePipeline,
    /// The `rays` stage's three entry points, one layout.
    pub(crate) rays: RaysPipelines,
    errors: Arc<Mutex<Vec<String>>>,
}

impl GpuContext {
    /// The best adapter there is, software ones included. `WGPU_ADAPTER_NAME`
    /// picks one by (part of) its name.
    pub fn new() -> Result<Self> {
        Self::open(false)?.ok_or_else(|| Error::NoGpu(LAVAPIPE_HINT.into()))
    }

    /// A hardware adapter, or None (for the `auto` backend). A hardware
    /// adapter that is there but cannot be opened is said out loud (on
    /// stderr) before the caller falls back to the CPU.
    pub fn new_hardware() -> Option<Self> {
        match Self::open(true) {
            Ok(ctx) => ctx,
            Err(e) => {
                say_fallback(&e);
                None
            }
        }
    }

    fn open(hardware_only: bool) -> Result<Option<Self>> {
        let fault = fault()?;
        if hardware_only && fault.is_none() && !may_have_hardware_gpu() {
            return Ok(None);
        }
        let inst = instance();
        let mut list = pollster::block_on(inst.enumerate_adapters(backends()));
        if let Ok(want) = std::env::var("WGPU_ADAPTER_NAME") {
            let want = want.to_lowercase();
            list.retain(|a| a.get_info().name.to_lowercase().contains(&want));
        }
        if hardware_only && fault.is_none() {
            list.retain(|a| a.get_info().device_type != wgpu::DeviceType::Cpu);
        }
        list.sort_by_key(|a| rank(a.get_info().device_type));
        let Some(adapter) = list.into_iter().next() else {
            return Ok(None);
        };
        Self::from_adapter(adapter, fault).map(Some)
    }

    fn from_adapter(adapter: wgpu::Adapter, fault: Option<Fault>) -> Result<Self> {
        let info = adapter.get_info();
        let alimits = adapter.limits();
        // Ask for the adapter's own buffer limits: large maps need them.
        let mut limits = wgpu::Limits {
            max_storage_buffer_binding_size: alimits.max_storage_buffer_binding_size,
            max_buffer_size: alimits.max_buffer_size,
            ..wgpu::Limits::default()
        };
        match fault {
            Some(Fault::Create) => limits.max_compute_workgroups_per_dimension = u32::MAX,
            Some(Fault::Oom) => {
                limits.max_storage_buffer_binding_size = 256;
                limits.max_buffer_size = 256;
            }
            _ => {}
        }
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("occmap"),
            // Timestamps time the stages (`occmap bench --json`) where there are any.
            required_features: adapter.features() & wgpu::Features::TIMESTAMP_QUERY,
            required_limits: limits.clone(),
            ..Default::default()
        }))
        .map_err(|e| Error::NoGpu(format!("could not open GPU {}: {e}", info.name)))?;
        let errors = Arc::new(Mutex::new(Vec::new()));
        let sink = errors.clone();
        device.on_uncaptured_error(Arc::new(move |e| {
            let what = match e {
                wgpu::Error::OutOfMemory { .. } => "out of GPU memory",
                wgpu::Error::Validation { .. } => "validation error",
                wgpu::Error::Internal { .. } => "internal error",
            };
            if let Ok(mut v) = sink.lock() {
                v.push(format!("{what}: {e}"));
            }
        }));
        let sink = errors.clone();
        let name = info.name.clone();
        // (Dropping the device at the end of a run also calls this; nobody
        // reads the errors then.)
        device.set_device_lost_callback(move |reason, message| {
            if let Ok(mut v) = sink.lock() {
                let sep = if message.is_empty() { "" } else { ": " };
                v.insert(
                    0,
                    format!("the device {name} was lost ({reason:?}{sep}{message})"),
                );
            }
        });
        let module = |name: &str, src: String| {
            device.create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some(name),
                source: wgpu::ShaderSource::Wgsl(src.into()),
            })
        };
        let pipeline = |name: &str, module: &wgpu::ShaderModule, constants: &[(&str, f64)]| {
            device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(name),
                layout: None,
                module,
                entry_point: Some("main"),
                compilation_options: wgpu::PipelineCompilationOptions {
                    constants,
                    ..Default::default()
                },
                cache: None,
            })
        };
        let [(rn, rs), (bn, bs), (tn, ts), (un, us)] = contract::stages();
        let rays = RaysPipelines::new(&device, rn, rs);
        let bricks = pipeline(bn, &module(bn, bs), &[]);
        let t = module(tn, ts);
        let traverse = [contract::POLICY_PER_SCAN, contract::POLICY_PER_RAY]
            .map(|p| pipeline(tn, &t, &[("POLICY", p as f64)]));
        let update = pipeline(un, &module(un, us), &[]);
        let ctx = GpuContext {
            device,
            queue,
            info,
            limits,
            bricks,
            traverse,
            update,
            rays,
            errors,
        };
        match fault {
            Some(Fault::Lost) => ctx.device.destroy(),
            Some(Fault::Validation) => ctx.invalid_copy(),
            _ => {}
        }
        // Runs the callbacks (device lost, errors) of what happened so far:
        // a device that is already lost is never handed out.
        let _ = ctx.device.poll(wgpu::PollType::Poll);
        ctx.check_errors()?;
        Ok(ctx)
    }

    /// A copy of 3 bytes (copies must be multiples of 4): a validation error.
    fn invalid_copy(&self) {
        let buffer = |usage| {
            self.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("fault"),
                size: 256,
                usage,
                mapped_at_creation: false,
            })
        };
        let src = buffer(wgpu::BufferUsages::COPY_SRC);
        let dst = buffer(wgpu::BufferUsages::COPY_DST);
        let mut enc = self.device.create_command_encoder(&Default::default());
        enc.copy_buffer_to_buffer(&src, 0, &dst, 0, 3);
        self.queue.submit([enc.finish()]);
    }

    /// The `traverse` pipeline of `policy` (POLICY_PER_SCAN or POLICY_PER_RAY).
    pub(crate) fn traverse(&self, policy: u32) -> &wgpu::ComputePipeline {
        &self.traverse[(policy == contract::POLICY_PER_RAY) as usize]
    }

    /// "llvmpipe (LLVM 15.0.6, 256 bits), Vulkan, Cpu"
    pub fn describe(&self) -> String {
        format!(
            "{}, {:?}, {:?}",
            self.info.name, self.info.backend, self.info.device_type
        )
    }

    /// True on a software adapter (lavapipe): correct, not fast.
    pub fn is_software(&self) -> bool {
        self.info.device_type == wgpu::DeviceType::Cpu
    }

    /// Largest buffer a stage may bind.
    pub fn max_binding(&self) -> u64 {
        self.limits
            .max_storage_buffer_binding_size
            .min(self.limits.max_buffer_size)
    }

    /// Fails with the first error the device reported since the last check.
    pub fn check_errors(&self) -> Result<()> {
        let mut v = self
            .errors
            .lock()
            .map_err(|_| Error::Gpu("poisoned".into()))?;
        if v.is_empty() {
            Ok(())
        } else {
            let first = v.remove(0);
            let more = v.len();
            v.clear();
            Err(Error::Gpu(if more > 0 {
                format!("{first} (and {more} more)")
            } else {
                first
            }))
        }
    }
}

/// The `rays` stage: `count`, `offsets` and `main` share one bind group
/// layout (written out, since each entry point uses only some bindings).
pub(crate) struct RaysPipelines {
    pub layout: wgpu::BindGroupLayout,
    pub count: wgpu::ComputePipeline,
    pub offsets: wgpu::ComputePipeline,
    pub main: wgpu::ComputePipeline,
}

impl RaysPipelines {
    fn new(device: &wgpu::Device, name: &str, src: String) -> Self {
        let entry = |binding: u32, ty: wgpu::BufferBindingType| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer {
                ty,
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        };
        let storage = |read_only| wgpu::BufferBindingType::Storage { read_only };
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some(name),
            entries: &[
                entry(0, wgpu::BufferBindingType::Uniform),
                entry(1, storage(true)),
                entry(2, storage(true)),
                entry(3, storage(false)),
                entry(4, storage(false)),
                entry(5, storage(false)),
            ],
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some(name),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some(name),
            source: wgpu::ShaderSource::Wgsl(src.into()),
        });
        let pipeline = |entry: &str| {
            device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(name),
                layout: Some(&pipeline_layout),
                module: &module,
                entry_point: Some(entry),
                compilation_options: Default::default(),
                cache: None,
            })
        };
        RaysPipelines {
            count: pipeline("count"),
            offsets: pipeline("offsets"),
            main: pipeline("main"),
            layout,
        }
    }
}

/// Says on stderr why `--backend auto` maps on the CPU after all.
pub(crate) fn say_fallback(e: &Error) {
    eprintln!("occmap: {e}; --backend auto falls back to the CPU");
}
