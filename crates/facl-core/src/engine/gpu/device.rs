//! Adapter selection and device creation. Honours `WGPU_BACKEND` (which backends to look at,
//! read by wgpu's `Backends::from_env`) and `WGPU_ADAPTER_NAME` (a case-insensitive part of the
//! adapter's name); otherwise the engine prefers a discrete GPU, then integrated, virtual and
//! finally software (CPU) adapters.

use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use serde::Serialize;

use crate::error::gpu::one_line;
use crate::error::{GpuError, GpuErrorKind, Result};

/// Storage buffers the kernel binds in one shader stage (see `shaders/trials.wgsl`).
pub const STORAGE_BUFFERS: u32 = 8;

/// The limits the engine plans with.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct AdapterLimits {
    /// Bytes one storage binding may span (lavapipe: 128 MiB; a GPU: often 2 GiB or more).
    pub max_storage_buffer_binding_size: u64,
    /// Bytes one buffer may hold.
    pub max_buffer_size: u64,
    /// Storage buffers a compute shader may bind.
    pub max_storage_buffers_per_shader_stage: u32,
    /// Invocations a workgroup may hold.
    pub max_compute_invocations_per_workgroup: u32,
    /// Largest workgroup along x (the kernel's workgroups are one-dimensional).
    pub max_compute_workgroup_size_x: u32,
    /// Workgroups one dispatch may launch along a dimension.
    pub max_compute_workgroups_per_dimension: u32,
    /// Bytes of workgroup memory (the rule lanes' reduction).
    pub max_compute_workgroup_storage_size: u32,
}

impl AdapterLimits {
    fn of(limits: &wgpu::Limits) -> Self {
        Self {
            max_storage_buffer_binding_size: limits.max_storage_buffer_binding_size,
            max_buffer_size: limits.max_buffer_size,
            max_storage_buffers_per_shader_stage: limits.max_storage_buffers_per_shader_stage,
            max_compute_invocations_per_workgroup: limits.max_compute_invocations_per_workgroup,
            max_compute_workgroup_size_x: limits.max_compute_workgroup_size_x,
            max_compute_workgroups_per_dimension: limits.max_compute_workgroups_per_dimension,
            max_compute_workgroup_storage_size: limits.max_compute_workgroup_storage_size,
        }
    }
}

/// What wgpu reports about one adapter and what the engine makes of it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct AdapterReport {
    /// The adapter's name as the driver gives it (profiles are matched by it).
    pub name: String,
    /// The graphics API wgpu reaches it through (`vulkan`, `gl`, `metal`, `dx12`).
    pub backend: String,
    /// `DiscreteGpu`, `IntegratedGpu`, `Cpu` (a software adapter), …
    pub device_type: String,
    /// The driver's name.
    pub driver: String,
    /// The driver's version and build, as it reports them.
    pub driver_info: String,
    /// The limits the engine plans by.
    pub limits: AdapterLimits,
    /// The smallest and largest subgroup the adapter may run, when it has wgpu's `SUBGROUP`
    /// feature (the rule lanes then sum through subgroup operations).
    pub subgroup_sizes: Option<[u32; 2]>,
    /// Why the engine cannot use it, if it cannot.
    pub unusable: Option<String>,
    /// Whether the engine would pick it (given WGPU_BACKEND and WGPU_ADAPTER_NAME).
    pub selected: bool,
}

impl AdapterReport {
    /// A CPU-type (software) adapter: lavapipe, llvmpipe, WARP.
    pub fn is_software(&self) -> bool {
        self.device_type == format!("{:?}", wgpu::DeviceType::Cpu)
    }
}

/// Settles, once per process and before the first instance, the environment the drivers read
/// when wgpu enumerates adapters; the binary, the tests and the examples all come through here.
///
/// - Without a desktop session (`WAYLAND_DISPLAY` unset and `XDG_RUNTIME_DIR` unset or not an
///   absolute path), the drivers' probe of Wayland presentation makes libwayland print "error:
///   XDG_RUNTIME_DIR is invalid or not set in the environment." per enumeration, though the
///   engine presents nothing. An absolute `WAYLAND_DISPLAY` naming no socket makes the probe fail
///   quietly.
/// - lavapipe runs compute on one thread unless `LP_NUM_THREADS` says otherwise; an unset one is
///   set to the cores this process may use. A value the user set is kept.
fn settle_driver_environment() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let absolute =
            |name| std::env::var_os(name).is_some_and(|v| v.to_string_lossy().starts_with('/'));
        let mut settings = Vec::new();
        if std::env::var_os("WAYLAND_DISPLAY").is_none() && !absolute("XDG_RUNTIME_DIR") {
            settings.push((
                "WAYLAND_DISPLAY",
                "/nonexistent/facl-no-wayland-session".to_string(),
            ));
        }
        if std::env::var_os("LP_NUM_THREADS").is_none() {
            let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
            settings.push(("LP_NUM_THREADS", cores.to_string()));
        }
        for (name, value) in settings {
            // SAFETY: no driver has been loaded yet (this runs before the first wgpu instance),
            // and Rust's own environment reads take the same lock as `set_var`. What could race
            // is C code calling `getenv` on another thread; the threads alive by then (a test
            // harness's, rayon's workers, a progress bar's) run Rust only, and any other that
            // opens a device waits on this `Once`.
            unsafe { std::env::set_var(name, value) };
        }
    });
}

fn instance() -> wgpu::Instance {
    settle_driver_environment();
    let mut descriptor = wgpu::InstanceDescriptor::new_without_display_handle();
    descriptor.backends = wgpu::Backends::all();
    // `with_env` narrows the backends to WGPU_BACKEND when it is set.
    wgpu::Instance::new(descriptor.with_env())
}

fn unusable(adapter: &wgpu::Adapter) -> Option<String> {
    let limits = adapter.limits();
    if !adapter
        .get_downlevel_capabilities()
        .flags
        .contains(wgpu::DownlevelFlags::COMPUTE_SHADERS)
    {
        return Some("no compute shaders".into());
    }
    if limits.max_storage_buffers_per_shader_stage < STORAGE_BUFFERS {
        return Some(format!(
            "binds {} storage buffers per stage, the kernel needs {STORAGE_BUFFERS}",
            limits.max_storage_buffers_per_shader_stage
        ));
    }
    None
}

/// Rank of a device type: lower is preferred.
fn preference(device_type: wgpu::DeviceType) -> u8 {
    match device_type {
        wgpu::DeviceType::DiscreteGpu => 0,
        wgpu::DeviceType::IntegratedGpu => 1,
        wgpu::DeviceType::VirtualGpu => 2,
        wgpu::DeviceType::Cpu => 3,
        wgpu::DeviceType::Other => 4,
    }
}

/// Index of the adapter the engine picks among `adapters`, or why none.
fn choose(adapters: &[wgpu::Adapter]) -> std::result::Result<usize, String> {
    let wanted = std::env::var("WGPU_ADAPTER_NAME")
        .ok()
        .map(|n| n.to_lowercase());
    let candidates = adapters
        .iter()
        .enumerate()
        .filter(|(_, a)| unusable(a).is_none());
    let chosen = match &wanted {
        Some(name) => candidates
            .filter(|(_, a)| a.get_info().name.to_lowercase().contains(name))
            .min_by_key(|(_, a)| preference(a.get_info().device_type)),
        None => candidates.min_by_key(|(_, a)| preference(a.get_info().device_type)),
    };
    chosen.map(|(i, _)| i).ok_or_else(|| {
        let seen: Vec<String> = adapters
            .iter()
            .map(|a| {
                let info = a.get_info();
                format!("{} ({})", info.name, info.backend)
            })
            .collect();
        let seen = if seen.is_empty() {
            "none".to_string()
        } else {
            seen.join(", ")
        };
        match wanted {
            Some(name) => format!(
                "no usable GPU adapter matches WGPU_ADAPTER_NAME={name:?}; adapters seen: {seen}"
            ),
            None => format!("no usable GPU adapter; adapters seen: {seen}"),
        }
    })
}

fn enumerate() -> Vec<wgpu::Adapter> {
    pollster::block_on(instance().enumerate_adapters(wgpu::Backends::all()))
}

/// Every adapter wgpu sees (within WGPU_BACKEND), and which one the engine would pick.
pub fn list_adapters() -> Vec<AdapterReport> {
    let adapters = enumerate();
    let chosen = choose(&adapters).ok();
    adapters
        .iter()
        .enumerate()
        .map(|(i, adapter)| report(adapter, chosen == Some(i)))
        .collect()
}

fn report(adapter: &wgpu::Adapter, selected: bool) -> AdapterReport {
    let info = adapter.get_info();
    AdapterReport {
        name: info.name,
        backend: info.backend.to_string(),
        device_type: format!("{:?}", info.device_type),
        driver: info.driver,
        driver_info: info.driver_info,
        limits: AdapterLimits::of(&adapter.limits()),
        subgroup_sizes: adapter
            .features()
            .contains(wgpu::Features::SUBGROUP)
            .then_some([info.subgroup_min_size, info.subgroup_max_size]),
        unusable: unusable(adapter),
        selected,
    }
}

/// A buffer of `size` bytes (rounded up to wgpu's copy alignment).
pub fn buffer(
    device: &wgpu::Device,
    label: &str,
    size: u64,
    usage: wgpu::BufferUsages,
) -> wgpu::Buffer {
    device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size: size.next_multiple_of(wgpu::COPY_BUFFER_ALIGNMENT),
        usage,
        mapped_at_creation: false,
    })
}

/// An open device on the chosen adapter, with the adapter's full limits granted.
pub struct Gpu {
    /// The wgpu device every buffer and pipeline lives on.
    pub device: wgpu::Device,
    /// Its queue, which every submission goes through.
    pub queue: wgpu::Queue,
    /// The limits granted (the adapter's own).
    pub limits: wgpu::Limits,
    /// What the adapter is, for reports and `run.json`.
    pub report: AdapterReport,
    /// Pipelines compiled so far, by their WGSL source: a sweep's chunks and a benchmark's
    /// repetitions compose the same kernel, and a software adapter takes seconds to compile it.
    pipelines: Mutex<HashMap<String, wgpu::ComputePipeline>>,
    /// The first error no error scope caught, or the device's loss: wgpu's default handler would
    /// panic; the engine reports it as an error instead (`check`).
    failure: Arc<Mutex<Option<GpuError>>>,
}

/// What wgpu reported (outside an error scope, or when one is popped) as a [`GpuError`].
fn reported(error: &wgpu::Error) -> GpuError {
    let message = one_line(&error.to_string());
    GpuError::new(match error {
        wgpu::Error::OutOfMemory { .. } => GpuErrorKind::OutOfMemory {
            bytes: None,
            message,
        },
        wgpu::Error::Validation { .. } | wgpu::Error::Internal { .. } => {
            GpuErrorKind::Validation(message)
        }
    })
}

impl Gpu {
    /// Opens the adapter the engine picks; a `NoAdapter` error says why when there is none.
    pub fn open() -> Result<Self> {
        let adapters = enumerate();
        let index = choose(&adapters).map_err(GpuErrorKind::NoAdapter)?;
        Self::open_adapter(&adapters[index], true)
    }

    /// Opens adapter `index` of `list_adapters()` (to measure every adapter, not only the
    /// engine's pick); a `NoAdapter` error when there is no such adapter or the engine cannot
    /// use it.
    pub fn open_index(index: usize) -> Result<Self> {
        let adapters = enumerate();
        let chosen = choose(&adapters).ok();
        let adapter = adapters.get(index).ok_or_else(|| {
            GpuErrorKind::NoAdapter(format!(
                "no GPU adapter {index}: wgpu sees {} (facl adapters lists them)",
                adapters.len()
            ))
        })?;
        if let Some(why) = unusable(adapter) {
            return Err(GpuErrorKind::NoAdapter(format!(
                "GPU adapter {index} ({}) is unusable: {why}",
                adapter.get_info().name
            ))
            .into());
        }
        Self::open_adapter(adapter, chosen == Some(index))
    }

    fn open_adapter(adapter: &wgpu::Adapter, selected: bool) -> Result<Self> {
        let limits = adapter.limits();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("facl"),
            required_features: adapter.features() & wgpu::Features::SUBGROUP,
            required_limits: limits.clone(),
            ..Default::default()
        }))
        .map_err(|e| {
            GpuError::new(GpuErrorKind::NoAdapter(one_line(&e.to_string())))
                .doing("opening the device")
                .on(&adapter.get_info().name)
        })?;
        let failure: Arc<Mutex<Option<GpuError>>> = Arc::default();
        let first = |failure: &Arc<Mutex<Option<GpuError>>>, what: GpuError| {
            let mut slot = failure.lock().unwrap_or_else(|e| e.into_inner());
            slot.get_or_insert(what);
        };
        let uncaptured = failure.clone();
        device.on_uncaptured_error(Arc::new(move |error| first(&uncaptured, reported(&error))));
        let lost = failure.clone();
        device.set_device_lost_callback(move |reason, message| {
            let message = one_line(&format!("{reason:?}: {message}"));
            first(&lost, GpuErrorKind::DeviceLost(message).into())
        });
        Ok(Self {
            device,
            queue,
            limits,
            report: report(adapter, selected),
            pipelines: Mutex::default(),
            failure,
        })
    }

    /// Fails with the first error the device reported outside an error scope, or its loss.
    pub fn check(&self) -> Result<()> {
        let failure = self.failure.lock().unwrap_or_else(|e| e.into_inner());
        match failure.as_ref() {
            Some(error) => Err(error.clone().on(&self.report.name).into()),
            None => Ok(()),
        }
    }

    /// Waits until the device has finished `submission` (everything submitted when `None`), at
    /// most `timeout` (`None`: as long as it takes); fails if it did not, or if the device
    /// reported an error or was lost meanwhile.
    pub fn wait(
        &self,
        submission: Option<wgpu::SubmissionIndex>,
        timeout: Option<Duration>,
    ) -> Result<()> {
        let polled = self.device.poll(wgpu::PollType::Wait {
            submission_index: submission,
            timeout,
        });
        // A device lost meanwhile is the cause of a failed wait: its error comes first.
        self.check()?;
        polled.map_err(|e| {
            let kind = match (e, timeout) {
                (wgpu::PollError::Timeout, Some(after)) => GpuErrorKind::Timeout { after },
                (e, _) => GpuErrorKind::Validation(one_line(&e.to_string())),
            };
            GpuError::new(kind)
                .doing("waiting for the device")
                .on(&self.report.name)
        })?;
        Ok(())
    }

    /// What the planner knows of this device (matched by the adapter's name).
    pub fn profile(&self) -> &'static super::profile::DeviceProfile {
        super::profile::for_adapter(&self.report.name)
    }

    /// This device as the planner sees it.
    pub fn model(&self) -> super::profile::DeviceModel {
        super::profile::DeviceModel {
            name: self.report.name.clone(),
            limits: self.limits.clone(),
            software: self.is_cpu(),
            profile: self.profile(),
            rates: self.profile().rates(),
            dispatches_overlap: !self.is_cpu()
                && self.report.backend != wgpu::Backend::Metal.to_string(),
            subgroup_size: self.report.subgroup_sizes.map(|[min, _]| min as usize),
        }
    }

    /// Whether the adapter is a CPU-type (software) one, such as lavapipe or llvmpipe.
    pub fn is_cpu(&self) -> bool {
        self.report.is_software()
    }

    /// A bind group for group 0 of `pipeline`: `buffers` at bindings 0, 1, … in order.
    pub fn bind_buffers(
        &self,
        label: &str,
        pipeline: &wgpu::ComputePipeline,
        buffers: &[&wgpu::Buffer],
    ) -> wgpu::BindGroup {
        let entries: Vec<wgpu::BindGroupEntry> = buffers
            .iter()
            .enumerate()
            .map(|(i, b)| wgpu::BindGroupEntry {
                binding: i as u32,
                resource: b.as_entire_binding(),
            })
            .collect();
        self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some(label),
            layout: &pipeline.get_bind_group_layout(0),
            entries: &entries,
        })
    }

    /// The compute pipeline of `source` (compiled once per source and entry point), turning
    /// WGSL and validation errors into `Validation` errors.
    pub fn compute_pipeline(
        &self,
        label: &str,
        source: &str,
        entry_point: &str,
    ) -> Result<wgpu::ComputePipeline> {
        let key = format!("{entry_point}\n{source}");
        let mut pipelines = self.pipelines.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(pipeline) = pipelines.get(&key) {
            return Ok(pipeline.clone());
        }
        let pipeline = self.compile_pipeline(label, source, entry_point)?;
        pipelines.insert(key, pipeline.clone());
        Ok(pipeline)
    }

    fn compile_pipeline(
        &self,
        label: &str,
        source: &str,
        entry_point: &str,
    ) -> Result<wgpu::ComputePipeline> {
        let scope = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let descriptor = wgpu::ShaderModuleDescriptor {
            label: Some(label),
            source: wgpu::ShaderSource::Wgsl(source.into()),
        };
        // Every runtime check but wgpu's loop bounding, which gives each loop a second counter
        // that keeps the shader compiler from unrolling it (the kernel's loops over learners,
        // inputs and fired rules unroll only to constant trip counts; on lavapipe the check cost
        // a third of territory 1v1's step, docs/performance.md).
        let mut checks = wgpu::ShaderRuntimeChecks::checked();
        checks.force_loop_bounding = false;
        // SAFETY: wgpu requires that no loop of the shader be infinite. Every shader the engine
        // compiles is its own (`shaders/`, composed with a generated header; a task sets only
        // constants), and each of their loops counts to a constant, to a field of the dispatch's
        // uniform, or to a count the host wrote (a trial's recorded episodes), stepping by at
        // least one, or halves its counter to zero (`powi`, the tree's strides).
        let module = unsafe { self.device.create_shader_module_trusted(descriptor, checks) };
        let pipeline = self
            .device
            .create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(label),
                layout: None,
                module: &module,
                entry_point: Some(entry_point),
                compilation_options: Default::default(),
                cache: None,
            });
        match pollster::block_on(scope.pop()) {
            Some(error) => Err(reported(&error)
                .doing(format!("compiling the {label} shader"))
                .on(&self.report.name)
                .into()),
            None => Ok(pipeline),
        }
    }
}
