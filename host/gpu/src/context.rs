//! wgpu context: adapter choice (hardware GPU vs lavapipe), precision choice (f64 kernels
//! where the adapter has SHADER_F64, else the f32/df64 kernels), device, error capture, and
//! small helpers for buffers and read-back.

use std::sync::{Arc, Mutex};

use wgpu::util::DeviceExt;

use super::{GpuError, GpuOptions};

/// Which adapter to use.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum AdapterPreference {
    /// A hardware GPU if there is one, else the software (CPU) Vulkan adapter.
    #[default]
    Auto,
    /// Only a hardware GPU (discrete, integrated or virtual).
    Hardware,
    /// Only a software Vulkan adapter (device type CPU: Mesa lavapipe).
    Software,
}

impl std::str::FromStr for AdapterPreference {
    type Err = String;
    /// auto | hardware | software (or lavapipe).
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "auto" => Ok(Self::Auto),
            "hardware" => Ok(Self::Hardware),
            "software" | "lavapipe" => Ok(Self::Software),
            _ => Err(format!("unknown adapter {s:?} (auto, hardware, software)")),
        }
    }
}

/// What kind of adapter was picked.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AdapterKind {
    Hardware,
    Software,
}

/// Numeric precision of the kernels.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Precision {
    /// `filter.wgsl`: f64 throughout; needs SHADER_F64.
    F64,
    /// `filter.wgsl` with the `F32` flag (`filter_f32.wgsl` beside it): f32 covariance with scaled error states, df64 whole values; runs
    /// on any adapter.
    F32,
}

impl Precision {
    pub fn name(self) -> &'static str {
        match self {
            Precision::F64 => "f64",
            Precision::F32 => "f32",
        }
    }
}

/// Which precision to ask for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum PrecisionPreference {
    /// F64 when the chosen adapter offers SHADER_F64, else F32.
    #[default]
    Auto,
    F64,
    F32,
}

impl std::str::FromStr for PrecisionPreference {
    type Err = String;
    /// auto | f64 | f32.
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "auto" => Ok(Self::Auto),
            "f64" => Ok(Self::F64),
            "f32" => Ok(Self::F32),
            _ => Err(format!("unknown precision {s:?} (auto, f64, f32)")),
        }
    }
}

impl From<Precision> for PrecisionPreference {
    fn from(p: Precision) -> Self {
        match p {
            Precision::F64 => Self::F64,
            Precision::F32 => Self::F32,
        }
    }
}

/// An open device with the facts the runners need.
pub struct GpuContext {
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub info: wgpu::AdapterInfo,
    pub kind: AdapterKind,
    /// Why this adapter and precision were chosen (for logs and `--backend auto`).
    pub reason: String,
    pub limits: wgpu::Limits,
    /// Whether the adapter offers SHADER_F64 (requested from the device only for F64).
    pub has_f64: bool,
    /// The precision of the kernels run on this context.
    pub precision: Precision,
    lost: Arc<Mutex<Option<String>>>,
    uncaptured: Arc<Mutex<Vec<String>>>,
}

fn is_hardware(t: wgpu::DeviceType) -> bool {
    matches!(t, wgpu::DeviceType::DiscreteGpu | wgpu::DeviceType::IntegratedGpu | wgpu::DeviceType::VirtualGpu)
}

fn rank(t: wgpu::DeviceType) -> u32 {
    match t {
        wgpu::DeviceType::DiscreteGpu => 0,
        wgpu::DeviceType::IntegratedGpu => 1,
        wgpu::DeviceType::VirtualGpu => 2,
        wgpu::DeviceType::Other => 3,
        wgpu::DeviceType::Cpu => 4,
    }
}

impl GpuContext {
    /// Open a Vulkan adapter according to `opts.adapter` and `opts.precision` (the other
    /// options are the batch's). Only the Vulkan backend is asked for, so that a missing
    /// Vulkan driver fails loudly instead of falling back to a GL adapter. F64 needs
    /// SHADER_F64 (only then is the feature requested); F32 takes any adapter; Auto takes the
    /// best adapter and F64 if it has SHADER_F64, else F32.
    pub fn new(opts: &GpuOptions) -> Result<Self, GpuError> {
        let (pref, prec) = (opts.adapter, opts.precision);
        // (Mesa warns, harmlessly, when XDG_RUNTIME_DIR is unset; .ci/run sets it. It is not
        // set here: changing the environment while other threads may read it is unsound.)
        let mut desc = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
        desc.backends = wgpu::Backends::VULKAN;
        let instance = wgpu::Instance::new(desc);
        let adapters = pollster::block_on(instance.enumerate_adapters(wgpu::Backends::VULKAN));
        let seen: Vec<String> = adapters
            .iter()
            .map(|a| {
                let i = a.get_info();
                format!("{} ({:?}, f64: {})", i.name, i.device_type, a.features().contains(wgpu::Features::SHADER_F64))
            })
            .collect();
        let mut candidates: Vec<&wgpu::Adapter> = adapters
            .iter()
            .filter(|a| prec != PrecisionPreference::F64 || a.features().contains(wgpu::Features::SHADER_F64))
            .filter(|a| {
                let t = a.get_info().device_type;
                match pref {
                    AdapterPreference::Auto => true,
                    AdapterPreference::Hardware => is_hardware(t),
                    AdapterPreference::Software => t == wgpu::DeviceType::Cpu,
                }
            })
            .collect();
        candidates.sort_by_key(|a| rank(a.get_info().device_type));
        let Some(adapter) = candidates.first() else {
            return Err(GpuError::NoAdapter {
                wanted: match prec {
                    PrecisionPreference::F64 => format!("{pref:?} Vulkan adapter with SHADER_F64"),
                    _ => format!("{pref:?} Vulkan adapter"),
                },
                seen: if seen.is_empty() { "none".into() } else { seen.join("; ") },
                // the driver hint only where Vulkan offers nothing at all (lavapipe missing)
                hint: if seen.is_empty() {
                    "; for the software adapter install mesa-vulkan-drivers (lavapipe)"
                } else {
                    ""
                },
            });
        };
        let info = adapter.get_info();
        let kind = if is_hardware(info.device_type) { AdapterKind::Hardware } else { AdapterKind::Software };
        let has_f64 = adapter.features().contains(wgpu::Features::SHADER_F64);
        let precision = match prec {
            PrecisionPreference::F64 => Precision::F64,
            PrecisionPreference::F32 => Precision::F32,
            PrecisionPreference::Auto if has_f64 => Precision::F64,
            PrecisionPreference::Auto => Precision::F32,
        };
        let adapter_why = match (pref, kind) {
            (AdapterPreference::Auto, AdapterKind::Hardware) => {
                format!("auto: hardware GPU {} ({:?}) found", info.name, info.device_type)
            }
            (AdapterPreference::Auto, AdapterKind::Software) => {
                format!(
                    "auto: no hardware Vulkan GPU (seen: {}), using software adapter {}",
                    seen.join("; "),
                    info.name
                )
            }
            (p, _) => format!("{p:?} requested: {} ({:?})", info.name, info.device_type),
        };
        let precision_why = match (prec, precision) {
            (PrecisionPreference::Auto, Precision::F64) => "precision f64 (auto: the adapter offers SHADER_F64)",
            (PrecisionPreference::Auto, Precision::F32) => {
                "precision f32 (auto: the adapter lacks SHADER_F64; df64 whole values, scaled f32 covariance)"
            }
            (_, Precision::F64) => "precision f64 (requested)",
            (_, Precision::F32) => "precision f32 (requested; df64 whole values, scaled f32 covariance)",
        };
        let reason = format!("{adapter_why}; {precision_why}");
        let limits = adapter.limits();
        let required_features =
            if precision == Precision::F64 { wgpu::Features::SHADER_F64 } else { wgpu::Features::empty() };
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("egi-gpu"),
            required_features,
            required_limits: limits.clone(),
            experimental_features: wgpu::ExperimentalFeatures::disabled(),
            memory_hints: wgpu::MemoryHints::Performance,
            trace: wgpu::Trace::Off,
        }))
        .map_err(|e| GpuError::RequestDevice { adapter: info.name.clone(), message: e.to_string() })?;
        let lost = Arc::new(Mutex::new(None));
        let l2 = lost.clone();
        device.set_device_lost_callback(move |reason, msg| {
            if let Ok(mut g) = l2.lock() {
                *g = Some(format!("{reason:?}: {msg}"));
            }
        });
        let uncaptured = Arc::new(Mutex::new(Vec::new()));
        let u2 = uncaptured.clone();
        device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
            if let Ok(mut g) = u2.lock() {
                g.push(e.to_string());
            }
        }));
        tracing::info!(adapter = %info.name, ?kind, %reason, "GPU context");
        Ok(GpuContext { device, queue, info, kind, reason, limits, has_f64, precision, lost, uncaptured })
    }

    /// The device-lost reason, if the device was lost.
    pub fn lost_reason(&self) -> Option<String> {
        self.lost.lock().ok().and_then(|g| g.clone())
    }

    /// Fail with an error naming `batch` if the device was lost or an uncaptured error occurred.
    pub fn check(&self, batch: &str) -> Result<(), GpuError> {
        if let Some(reason) = self.lost_reason() {
            return Err(GpuError::DeviceLost { batch: batch.into(), reason });
        }
        if let Ok(mut g) = self.uncaptured.lock() {
            if !g.is_empty() {
                let message = g.join("; ");
                g.clear();
                return Err(GpuError::Validation { batch: batch.into(), message });
            }
        }
        Ok(())
    }

    /// Compile a WGSL module and a compute pipeline per entry point (layout from the shader),
    /// with validation errors reported instead of panicking.
    pub fn compute_pipelines(
        &self,
        label: &str,
        source: &str,
        entries: &[&str],
    ) -> Result<Vec<wgpu::ComputePipeline>, GpuError> {
        self.compute_pipelines_with(label, source, entries, &[])
    }

    /// The same with values for the module's pipeline-overridable constants (`override NAME`),
    /// e.g. the filter kernels' workgroup size `WG_SIZE` (naga substitutes them before the
    /// backend compiles the module).
    pub fn compute_pipelines_with(
        &self,
        label: &str,
        source: &str,
        entries: &[&str],
        constants: &[(&str, f64)],
    ) -> Result<Vec<wgpu::ComputePipeline>, GpuError> {
        let scope = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = self.device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some(label),
            source: wgpu::ShaderSource::Wgsl(source.into()),
        });
        let pipes = entries
            .iter()
            .map(|e| {
                self.device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                    label: Some(e),
                    layout: None,
                    module: &module,
                    entry_point: Some(e),
                    compilation_options: wgpu::PipelineCompilationOptions { constants, ..Default::default() },
                    cache: None,
                })
            })
            .collect();
        if let Some(err) = pollster::block_on(scope.pop()) {
            return Err(GpuError::Shader { module: label.into(), message: err.to_string() });
        }
        Ok(pipes)
    }

    pub fn storage_init(&self, label: &str, bytes: &[u8], writable: bool) -> wgpu::Buffer {
        let mut usage = wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST;
        if writable {
            usage |= wgpu::BufferUsages::COPY_SRC;
        }
        // wgpu refuses zero-sized bindings and bindings smaller than one array element
        let padded;
        let contents = if bytes.len() < 256 {
            let mut v = bytes.to_vec();
            v.resize(256, 0);
            padded = v;
            &padded[..]
        } else {
            bytes
        };
        self.device.create_buffer_init(&wgpu::util::BufferInitDescriptor { label: Some(label), contents, usage })
    }

    pub fn storage_empty(&self, label: &str, size: u64) -> wgpu::Buffer {
        self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size: size.max(256).div_ceil(8) * 8,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::COPY_SRC,
            mapped_at_creation: false,
        })
    }

    pub fn uniform(&self, label: &str, bytes: &[u8]) -> wgpu::Buffer {
        self.device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some(label),
            contents: bytes,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        })
    }

    /// Wait for the queue, failing with an error naming `batch` on device loss.
    pub fn wait(&self, batch: &str) -> Result<(), GpuError> {
        self.device.poll(wgpu::PollType::wait_indefinitely()).map_err(|e| GpuError::DeviceLost {
            batch: batch.into(),
            reason: self.lost_reason().unwrap_or_else(|| e.to_string()),
        })?;
        self.check(batch)
    }

    /// Copy `size` bytes of `src` back to the host.
    pub fn read_back(&self, batch: &str, src: &wgpu::Buffer, size: u64) -> Result<Vec<u8>, GpuError> {
        let staging = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("read-back"),
            size,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut enc = self.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("read-back") });
        enc.copy_buffer_to_buffer(src, 0, &staging, 0, size);
        self.queue.submit([enc.finish()]);
        let (tx, rx) = std::sync::mpsc::channel();
        staging.slice(..).map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.wait(batch)?;
        match rx.recv() {
            Ok(Ok(())) => {}
            Ok(Err(e)) => return Err(GpuError::Map { batch: batch.into(), message: e.to_string() }),
            Err(e) => return Err(GpuError::Map { batch: batch.into(), message: e.to_string() }),
        }
        let view = staging
            .slice(..)
            .get_mapped_range()
            .map_err(|e| GpuError::Map { batch: batch.into(), message: e.to_string() })?;
        let out = view.to_vec();
        drop(view);
        staging.unmap();
        Ok(out)
    }

    /// Read `n` values of `T` back from `src`.
    pub fn read_pod<T: bytemuck::Pod>(&self, batch: &str, src: &wgpu::Buffer, n: usize) -> Result<Vec<T>, GpuError> {
        let bytes = self.read_back(batch, src, (n * std::mem::size_of::<T>()) as u64)?;
        Ok(bytemuck::pod_collect_to_vec(&bytes))
    }
}
