//! Finding an adapter and opening a device, headless.

use crate::error::{Error, Result};
use crate::stage;
use std::sync::{Arc, Mutex};

/// What to tell someone whose machine has no Vulkan driver.
pub const LAVAPIPE_HINT: &str = "no GPU adapter found. occmap's GPU path needs a Vulkan driver; \
on a machine without a GPU install Mesa's software rasteriser lavapipe: \
`sudo apt-get install -y mesa-vulkan-drivers libvulkan1` (Debian/Ubuntu), \
or run with `--backend cpu`";

/// One adapter as `occmap info --gpu` reports it.
#[derive(Clone, Debug, serde::Serialize)]
pub struct AdapterReport {
    pub name: String,
    pub backend: String,
    pub device_type: String,
    pub driver: String,
    pub max_storage_buffer_binding_size: u64,
    pub max_buffer_size: u64,
    pub max_compute_workgroups_per_dimension: u32,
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
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub info: wgpu::AdapterInfo,
    pub limits: wgpu::Limits,
    pub(crate) bricks: wgpu::ComputePipeline,
    pub(crate) traverse: wgpu::ComputePipeline,
    pub(crate) update: wgpu::ComputePipeline,
    errors: Arc<Mutex<Vec<String>>>,
}

impl GpuContext {
    /// The best adapter there is, software ones included. `WGPU_ADAPTER_NAME`
    /// picks one by (part of) its name.
    pub fn new() -> Result<Self> {
        Self::open(false)?.ok_or_else(|| Error::NoGpu(LAVAPIPE_HINT.into()))
    }

    /// A hardware adapter, or None (for the `auto` backend).
    pub fn new_hardware() -> Option<Self> {
        Self::open(true).ok().flatten()
    }

    fn open(hardware_only: bool) -> Result<Option<Self>> {
        let inst = instance();
        let mut list = pollster::block_on(inst.enumerate_adapters(backends()));
        if let Ok(want) = std::env::var("WGPU_ADAPTER_NAME") {
            let want = want.to_lowercase();
            list.retain(|a| a.get_info().name.to_lowercase().contains(&want));
        }
        if hardware_only {
            list.retain(|a| a.get_info().device_type != wgpu::DeviceType::Cpu);
        }
        list.sort_by_key(|a| rank(a.get_info().device_type));
        let Some(adapter) = list.into_iter().next() else {
            return Ok(None);
        };
        Self::from_adapter(adapter).map(Some)
    }

    fn from_adapter(adapter: wgpu::Adapter) -> Result<Self> {
        let info = adapter.get_info();
        let alimits = adapter.limits();
        // Ask for the adapter's own buffer limits: large maps need them.
        let limits = wgpu::Limits {
            max_storage_buffer_binding_size: alimits.max_storage_buffer_binding_size,
            max_buffer_size: alimits.max_buffer_size,
            ..wgpu::Limits::default()
        };
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("occmap"),
            required_features: wgpu::Features::empty(),
            required_limits: limits.clone(),
            ..Default::default()
        }))
        .map_err(|e| Error::NoGpu(format!("could not open {}: {e}", info.name)))?;
        let errors = Arc::new(Mutex::new(Vec::new()));
        let sink = errors.clone();
        device.on_uncaptured_error(Arc::new(move |e| {
            if let Ok(mut v) = sink.lock() {
                v.push(e.to_string());
            }
        }));
        let pipeline = |name: &str, src: String| {
            let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some(name),
                source: wgpu::ShaderSource::Wgsl(src.into()),
            });
            device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(name),
                layout: None,
                module: &module,
                entry_point: Some("main"),
                compilation_options: Default::default(),
                cache: None,
            })
        };
        let [(bn, bs), (tn, ts), (un, us)] = stage::stages();
        let bricks = pipeline(bn, bs);
        let traverse = pipeline(tn, ts);
        let update = pipeline(un, us);
        let ctx = GpuContext {
            device,
            queue,
            info,
            limits,
            bricks,
            traverse,
            update,
            errors,
        };
        ctx.check_errors()?;
        Ok(ctx)
    }

    /// "llvmpipe (LLVM 15.0.6, 256 bits), Vulkan, Cpu"
    pub fn describe(&self) -> String {
        format!(
            "{}, {:?}, {:?}",
            self.info.name, self.info.backend, self.info.device_type
        )
    }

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
