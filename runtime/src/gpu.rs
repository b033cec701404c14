//! The wgpu context: instance, adapter, device and queue, headless or for a window's surface.
//!
//! The adapter is chosen in this order: Vulkan before other backends, then discrete, integrated,
//! virtual, CPU (lavapipe) and other devices. `WGPU_BACKEND` (e.g. `gl`) narrows the backends;
//! [`GpuOptions`] (`--backend vulkan|gl`, `--adapter NAME` on every command) choose explicitly,
//! `--backend` overriding `WGPU_BACKEND`.
//! Optional features are requested when the adapter has them, and every one that is missing is
//! listed by [`Capabilities::report`], together with what the player does instead:
//!
//! | feature | used for | without it |
//! |---|---|---|
//! | `TIMESTAMP_QUERY` | per-pass GPU timings | timings reported as unavailable |
//! | `TIMESTAMP_QUERY_INSIDE_ENCODERS`, `_PASSES` | finer timings | pass-boundary timings only |
//! | `PIPELINE_STATISTICS_QUERY` | vertex/fragment invocation counts | not reported |
//! | `TEXTURE_COMPRESSION_BC` | BC7/BC5 textures of the pack | each BC texture is replaced by a placeholder, with a warning |
//! | `POLYGON_MODE_LINE` | a wireframe debug view (requested; the view is not built yet) | none |
//! | `FLOAT32_BLENDABLE` | `rgba32f` light buffers (deferred/inferred lighting) | `rgba16f`, with a warning |
//! | `RG11B10UFLOAT_RENDERABLE` | `rg11b10f` light buffers | `rgba16f`, with a warning |
//!
//! On a CPU or integrated adapter `MAPPABLE_PRIMARY_BUFFERS` is also requested (when offered),
//! so that the pack's vertex and index data are written into the buffers' own memory without a
//! staging copy (see [`crate::pack`]); it is not an optional feature the report lists.
//!
//! Validation errors of wgpu are not panics here: they are collected ([`GpuContext::take_errors`])
//! and turned into errors by the caller.

use std::fmt::Write as _;
use std::sync::{Arc, Mutex};

/// An optional feature, its use and its fallback.
struct Wanted {
    feature: wgpu::Features,
    name: &'static str,
    fallback: &'static str,
}

const WANTED: [Wanted; 8] = [
    Wanted {
        feature: wgpu::Features::TIMESTAMP_QUERY,
        name: "TIMESTAMP_QUERY",
        fallback: "no GPU pass timings",
    },
    Wanted {
        feature: wgpu::Features::TIMESTAMP_QUERY_INSIDE_ENCODERS,
        name: "TIMESTAMP_QUERY_INSIDE_ENCODERS",
        fallback: "timings at pass boundaries only",
    },
    Wanted {
        feature: wgpu::Features::TIMESTAMP_QUERY_INSIDE_PASSES,
        name: "TIMESTAMP_QUERY_INSIDE_PASSES",
        fallback: "timings at pass boundaries only",
    },
    Wanted {
        feature: wgpu::Features::PIPELINE_STATISTICS_QUERY,
        name: "PIPELINE_STATISTICS_QUERY",
        fallback: "no shader invocation counts",
    },
    Wanted {
        feature: wgpu::Features::TEXTURE_COMPRESSION_BC,
        name: "TEXTURE_COMPRESSION_BC",
        fallback: "BC7/BC5 textures are replaced by placeholders",
    },
    Wanted {
        feature: wgpu::Features::POLYGON_MODE_LINE,
        name: "POLYGON_MODE_LINE",
        fallback: "the wireframe debug view uses a barycentric shader",
    },
    Wanted {
        feature: wgpu::Features::FLOAT32_BLENDABLE,
        name: "FLOAT32_BLENDABLE",
        fallback: "light-buffer format rgba32f falls back to rgba16f",
    },
    Wanted {
        feature: wgpu::Features::RG11B10UFLOAT_RENDERABLE,
        name: "RG11B10UFLOAT_RENDERABLE",
        fallback: "light-buffer format rg11b10f falls back to rgba16f",
    },
];

/// What the device can do beyond the WebGPU baseline.
#[derive(Debug, Clone)]
pub struct Capabilities {
    /// The optional features requested and granted.
    pub features: wgpu::Features,
    /// Optional features the adapter lacks.
    pub missing: wgpu::Features,
    /// Nanoseconds per timestamp tick.
    pub timestamp_period_ns: f32,
    pub limits: wgpu::Limits,
}

impl Capabilities {
    pub fn timestamps(&self) -> bool {
        self.features.contains(wgpu::Features::TIMESTAMP_QUERY)
    }
    pub fn pipeline_statistics(&self) -> bool {
        self.features
            .contains(wgpu::Features::PIPELINE_STATISTICS_QUERY)
    }
    pub fn bc(&self) -> bool {
        self.features
            .contains(wgpu::Features::TEXTURE_COMPRESSION_BC)
    }
    pub fn wireframe(&self) -> bool {
        self.features.contains(wgpu::Features::POLYGON_MODE_LINE)
    }

    /// Every optional feature the player asks for: (name, granted, what it does without).
    pub fn optional(&self) -> Vec<(&'static str, bool, &'static str)> {
        WANTED
            .iter()
            .map(|w| (w.name, self.features.contains(w.feature), w.fallback))
            .collect()
    }

    /// One line per optional feature: granted, or missing and what the player does instead.
    pub fn report(&self) -> String {
        let mut out = String::new();
        for w in &WANTED {
            if self.features.contains(w.feature) {
                let _ = writeln!(out, "  feature {:<32} yes", w.name);
            } else {
                let _ = writeln!(out, "  feature {:<32} MISSING: {}", w.name, w.fallback);
            }
        }
        out
    }
}

/// Why no GPU context could be made.
#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    #[error("no GPU adapter found (backends tried: {backends}). On Linux without a GPU install Mesa's lavapipe: apt-get install -y mesa-vulkan-drivers")]
    NoAdapter { backends: String },
    #[error("--adapter {wanted:?} matches no adapter (backends tried: {backends}); adapters found: {}", adapter_list(.found))]
    NoMatchingAdapter {
        wanted: String,
        backends: String,
        /// "name (backend, device type)" of every adapter seen.
        found: Vec<String>,
    },
    #[error("the adapter refused a device: {0}")]
    Device(String),
    #[error("GPU error: {0}")]
    Validation(String),
    #[error("cannot create a surface for the window: {0}")]
    Surface(String),
}

fn adapter_list(found: &[String]) -> String {
    if found.is_empty() {
        "none".into()
    } else {
        found.join("; ")
    }
}

/// A graphics API `--backend` can name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Backend {
    /// Vulkan (lavapipe on a machine without a GPU).
    Vulkan,
    /// OpenGL / OpenGL ES through EGL (llvmpipe on a machine without a GPU).
    Gl,
}

impl Backend {
    /// The wgpu backend set of this API.
    pub fn backends(self) -> wgpu::Backends {
        match self {
            Backend::Vulkan => wgpu::Backends::VULKAN,
            Backend::Gl => wgpu::Backends::GL,
        }
    }

    /// The name `--backend` takes.
    pub fn name(self) -> &'static str {
        match self {
            Backend::Vulkan => "vulkan",
            Backend::Gl => "gl",
        }
    }
}

/// `--backend` and `--adapter`: what renders. Flattened into every command of `player` and
/// into `shadelab`.
#[derive(Debug, Clone, Default, PartialEq, Eq, clap::Args)]
pub struct GpuOptions {
    /// Graphics API: vulkan or gl (default: Vulkan, else any other; overrides WGPU_BACKEND).
    #[arg(long, value_enum, value_name = "API")]
    pub backend: Option<Backend>,
    /// Adapter whose name contains NAME, case-insensitively (default: the first of discrete,
    /// integrated, virtual, CPU).
    #[arg(long, value_name = "NAME")]
    pub adapter: Option<String>,
}

impl GpuOptions {
    /// The backend sets to try, in order: `--backend` alone when given, else
    /// [`backend_candidates`].
    pub fn candidates(&self) -> Vec<wgpu::Backends> {
        match self.backend {
            Some(b) => vec![b.backends()],
            None => backend_candidates(),
        }
    }

    /// The same options as command-line arguments, for a child process.
    pub fn to_args(&self) -> Vec<String> {
        let mut args = Vec::new();
        if let Some(b) = self.backend {
            args.extend(["--backend".to_string(), b.name().to_string()]);
        }
        if let Some(a) = &self.adapter {
            args.extend(["--adapter".to_string(), a.clone()]);
        }
        args
    }
}

/// "name (backend, device type)".
fn adapter_line(info: &wgpu::AdapterInfo) -> String {
    format!("{} ({:?}, {:?})", info.name, info.backend, info.device_type)
}

/// Instance, adapter, device, queue and what they can do.
pub struct GpuContext {
    pub instance: wgpu::Instance,
    pub adapter: wgpu::Adapter,
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub caps: Capabilities,
    pub info: wgpu::AdapterInfo,
    errors: Arc<Mutex<Vec<String>>>,
}

fn device_rank(t: wgpu::DeviceType) -> u32 {
    match t {
        wgpu::DeviceType::DiscreteGpu => 0,
        wgpu::DeviceType::IntegratedGpu => 1,
        wgpu::DeviceType::VirtualGpu => 2,
        wgpu::DeviceType::Cpu => 3,
        wgpu::DeviceType::Other => 4,
    }
}

/// The backend sets to try, in order: `WGPU_BACKEND` when set, else Vulkan alone (so no GL/EGL
/// initialisation noise when Vulkan works), then every other backend.
pub fn backend_candidates() -> Vec<wgpu::Backends> {
    match wgpu::Backends::from_env() {
        Some(b) => vec![b],
        None => vec![
            wgpu::Backends::VULKAN,
            wgpu::Backends::all().difference(wgpu::Backends::VULKAN),
        ],
    }
}

/// A new instance for `backends`.
pub fn new_instance(backends: wgpu::Backends) -> wgpu::Instance {
    let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
    desc.backends = backends;
    wgpu::Instance::new(desc)
}

impl GpuContext {
    /// A context without a window, on the default backend and adapter.
    pub fn headless() -> Result<GpuContext, GpuError> {
        Self::headless_with(&GpuOptions::default())
    }

    /// A context without a window, on the backend and adapter `options` choose.
    pub fn headless_with(options: &GpuOptions) -> Result<GpuContext, GpuError> {
        let mut errors = Vec::new();
        for backends in options.candidates() {
            match Self::with_instance_for(
                new_instance(backends),
                backends,
                None,
                options.adapter.as_deref(),
            ) {
                Ok(ctx) => return Ok(ctx),
                Err(e) => errors.push(e),
            }
        }
        Err(merge_errors(errors))
    }

    /// A context whose adapter can present to `surface` (when given), made from `instance`
    /// (the one the surface was created from).
    pub fn with_instance(
        instance: wgpu::Instance,
        backends: wgpu::Backends,
        surface: Option<&wgpu::Surface<'_>>,
    ) -> Result<GpuContext, GpuError> {
        Self::with_instance_for(instance, backends, surface, None)
    }

    /// [`GpuContext::with_instance`] on an adapter whose name contains `adapter`
    /// (case-insensitively), when given.
    pub fn with_instance_for(
        instance: wgpu::Instance,
        backends: wgpu::Backends,
        surface: Option<&wgpu::Surface<'_>>,
        adapter: Option<&str>,
    ) -> Result<GpuContext, GpuError> {
        let mut adapters = pollster::block_on(instance.enumerate_adapters(backends));
        if let Some(s) = surface {
            adapters.retain(|a| a.is_surface_supported(s));
        }
        if let Some(wanted) = adapter {
            let found: Vec<String> = adapters
                .iter()
                .map(|a| adapter_line(&a.get_info()))
                .collect();
            let needle = wanted.to_lowercase();
            adapters.retain(|a| a.get_info().name.to_lowercase().contains(&needle));
            if adapters.is_empty() {
                return Err(GpuError::NoMatchingAdapter {
                    wanted: wanted.to_string(),
                    backends: format!("{backends:?}"),
                    found,
                });
            }
        }
        adapters.sort_by_key(|a| {
            let info = a.get_info();
            (
                u32::from(info.backend != wgpu::Backend::Vulkan),
                device_rank(info.device_type),
            )
        });
        let Some(adapter) = adapters.into_iter().next() else {
            return Err(GpuError::NoAdapter {
                backends: format!("{backends:?}"),
            });
        };
        let info = adapter.get_info();
        let available = adapter.features();
        let mut wanted = wgpu::Features::empty();
        for w in &WANTED {
            wanted |= w.feature;
        }
        let mut features = available & wanted;
        // The "inside" timestamp features are only valid together with TIMESTAMP_QUERY.
        if !features.contains(wgpu::Features::TIMESTAMP_QUERY) {
            features.remove(
                wgpu::Features::TIMESTAMP_QUERY_INSIDE_ENCODERS
                    | wgpu::Features::TIMESTAMP_QUERY_INSIDE_PASSES,
            );
        }
        if !features.contains(wgpu::Features::TIMESTAMP_QUERY_INSIDE_ENCODERS) {
            features.remove(wgpu::Features::TIMESTAMP_QUERY_INSIDE_PASSES);
        }
        // Where the device's memory is the host's, a mappable vertex or index buffer costs
        // nothing, and the pack's bulk data is written into the buffers' own memory instead
        // of through a staging copy (`pack::buffer_from_bytes`). Not on discrete GPUs, whose
        // host-visible memory is slower for the GPU to read.
        if matches!(
            info.device_type,
            wgpu::DeviceType::Cpu | wgpu::DeviceType::IntegratedGpu
        ) && available.contains(wgpu::Features::MAPPABLE_PRIMARY_BUFFERS)
        {
            features |= wgpu::Features::MAPPABLE_PRIMARY_BUFFERS;
        }
        let limits = adapter.limits();
        let required_limits = wgpu::Limits {
            max_storage_buffer_binding_size: limits.max_storage_buffer_binding_size,
            max_buffer_size: limits.max_buffer_size,
            max_texture_dimension_2d: limits.max_texture_dimension_2d,
            max_color_attachment_bytes_per_sample: limits.max_color_attachment_bytes_per_sample,
            ..wgpu::Limits::default()
        }
        .using_resolution(limits.clone());
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("shadelab device"),
            required_features: features,
            required_limits: required_limits.clone(),
            experimental_features: wgpu::ExperimentalFeatures::disabled(),
            memory_hints: wgpu::MemoryHints::Performance,
            trace: wgpu::Trace::Off,
        }))
        .map_err(|e| GpuError::Device(e.to_string()))?;
        let errors = Arc::new(Mutex::new(Vec::new()));
        let sink = errors.clone();
        device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
            let msg = e.to_string();
            eprintln!("wgpu error: {msg}");
            if let Ok(mut v) = sink.lock() {
                v.push(msg);
            }
        }));
        let caps = Capabilities {
            features,
            missing: wanted.difference(features),
            timestamp_period_ns: queue.get_timestamp_period(),
            limits: device.limits(),
        };
        Ok(GpuContext {
            instance,
            adapter,
            device,
            queue,
            caps,
            info,
            errors,
        })
    }

    /// "name (backend, driver info)".
    pub fn describe(&self) -> String {
        let i = &self.info;
        format!(
            "{} ({:?}, {:?}, driver {} {})",
            i.name, i.backend, i.device_type, i.driver, i.driver_info
        )
    }

    /// The GPU errors reported since the last call.
    pub fn take_errors(&self) -> Vec<String> {
        match self.errors.lock() {
            Ok(mut v) => std::mem::take(&mut *v),
            Err(_) => vec!["GPU error log poisoned".into()],
        }
    }

    /// Err with every GPU error reported since the last call, if any.
    pub fn check_errors(&self) -> Result<(), GpuError> {
        let errors = self.take_errors();
        if errors.is_empty() {
            Ok(())
        } else {
            Err(GpuError::Validation(errors.join("; ")))
        }
    }

    /// Blocks until the GPU has finished the submitted work.
    pub fn wait(&self) {
        let _ = self.device.poll(wgpu::PollType::wait_indefinitely());
    }
}

/// One error for a failed search over several backend sets: the adapters no `--adapter`
/// matched, merged, when every set failed that way; else the last error.
pub fn merge_errors(errors: Vec<GpuError>) -> GpuError {
    let all_unmatched = !errors.is_empty()
        && errors
            .iter()
            .all(|e| matches!(e, GpuError::NoMatchingAdapter { .. }));
    if all_unmatched {
        let (mut wanted, mut backends, mut found) = (String::new(), Vec::new(), Vec::new());
        for e in errors {
            if let GpuError::NoMatchingAdapter {
                wanted: w,
                backends: b,
                found: f,
            } = e
            {
                wanted = w;
                backends.push(b);
                found.extend(f);
            }
        }
        return GpuError::NoMatchingAdapter {
            wanted,
            backends: backends.join(", "),
            found,
        };
    }
    errors
        .into_iter()
        .next_back()
        .unwrap_or(GpuError::NoAdapter {
            backends: "none".into(),
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Runs on lavapipe in CI: a context exists and its capabilities are reported.
    #[test]
    fn headless_context_reports_its_capabilities() {
        let ctx = GpuContext::headless().expect("a GPU adapter (lavapipe in CI)");
        let report = ctx.caps.report();
        println!("adapter: {}\n{report}", ctx.describe());
        assert_eq!(report.lines().count(), WANTED.len());
        assert!(ctx.take_errors().is_empty());
    }

    #[test]
    fn gpu_options_pass_on_as_arguments() {
        let o = GpuOptions {
            backend: Some(Backend::Gl),
            adapter: Some("llvm pipe".into()),
        };
        assert_eq!(o.to_args(), ["--backend", "gl", "--adapter", "llvm pipe"]);
        assert_eq!(o.candidates(), vec![wgpu::Backends::GL]);
        assert!(GpuOptions::default().to_args().is_empty());
    }

    #[test]
    fn an_unmatched_adapter_lists_the_adapters_found() {
        let e = GpuContext::headless_with(&GpuOptions {
            backend: Some(Backend::Vulkan),
            adapter: Some("no-such-gpu".into()),
        })
        .err()
        .expect("no adapter is called no-such-gpu");
        let msg = e.to_string();
        assert!(msg.contains("--adapter \"no-such-gpu\""), "{msg}");
        assert!(msg.contains("(Vulkan, "), "{msg}");
    }
}
