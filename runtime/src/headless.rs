//! Headless rendering: `player render`, `player PACK --measure-load` and the `shadelab`
//! command's shots, as one session type that tests call directly.
//!
//! A [`Headless`] session holds a GPU context. [`Headless::render`] opens a pack, uploads it,
//! renders one frame as its [`HeadlessOptions`] say (technique, camera, size, time, precision
//! settings) into an offscreen `Rgba8Unorm` image (the resolve pass encodes sRGB), reads it
//! back and reports the adapter, the counters, the GPU pass timings, the load timings and
//! the settings the renderer used. [`Headless::render_to_file`] also writes the PNG;
//! [`RenderReport::load_text`] formats the load timings (`--measure-load`).

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use crate::camera::View;
use crate::cli::{CameraChoice, NoSuchCamera, SettingsUse};
use crate::cull::Counters;
use crate::gpu::{GpuContext, GpuError, GpuOptions};
use crate::image::Image;
use crate::memory::{self, MemorySample};
use crate::pack::{PackFile, PackOpenError};
use crate::renderer::targets::RenderTarget;
use crate::renderer::{
    FrameInputs, GBufferSettings, GpuScene, PassTiming, RenderError, Renderer, Technique,
};
use crate::scene::Scene;
use crate::shaders::ShaderLibrary;

/// The output format of headless frames.
pub const OUTPUT_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;

/// Errors of the player's commands. Each names what failed.
#[derive(Debug, thiserror::Error)]
pub enum PlayerError {
    #[error(transparent)]
    Pack(#[from] PackOpenError),
    #[error(transparent)]
    Gpu(#[from] GpuError),
    #[error(transparent)]
    Render(#[from] RenderError),
    #[error(transparent)]
    Camera(#[from] NoSuchCamera),
    #[error("invalid size {0:?}: expected WIDTHxHEIGHT, e.g. 320x180, each 1..=16384")]
    BadSize(String),
    #[error("{path}: cannot write the image: {cause}")]
    WriteImage {
        path: PathBuf,
        cause: image::ImageError,
    },
    #[error("reading the frame back from the GPU failed: {0}")]
    Readback(String),
    #[error("--debug-view {view}: renderer {technique} does not draw it; its views: {}", crate::renderer::debug::names_of(*technique))]
    NoDebugView {
        view: crate::renderer::settings::DebugView,
        technique: Technique,
    },
}

/// Parses `WIDTHxHEIGHT`.
pub fn parse_size(s: &str) -> Result<(u32, u32), PlayerError> {
    let bad = || PlayerError::BadSize(s.to_string());
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(bad)?;
    let w: u32 = w.trim().parse().map_err(|_| bad())?;
    let h: u32 = h.trim().parse().map_err(|_| bad())?;
    if !(1..=16384).contains(&w) || !(1..=16384).contains(&h) {
        return Err(bad());
    }
    Ok((w, h))
}

/// What to render.
#[derive(Debug, Clone, PartialEq)]
pub struct HeadlessOptions {
    pub technique: Technique,
    /// The view: a scene camera by index or name, the framing camera, or the default (camera
    /// 0, or the framing camera when the scene has none).
    pub camera: CameraChoice,
    pub width: u32,
    pub height: u32,
    /// Animation time, seconds.
    pub time: f64,
    /// Also read the HDR target back and count non-finite values (tests).
    pub check_finite: bool,
    /// The deferred techniques' precision settings (forward shading ignores them).
    pub settings: GBufferSettings,
    /// docs/SHADING.md's headlight for a scene without point, spot or directional light
    /// (`--no-headlight` sets `false`).
    pub headlight: bool,
    /// Every feature forced on (`--all-features`, docs/FEATURES.md): every variant bit the
    /// meshes' streams allow, every light kind, no pass skipped.
    pub all_features: bool,
}

impl Default for HeadlessOptions {
    fn default() -> Self {
        HeadlessOptions {
            technique: Technique::Forward,
            camera: CameraChoice::Default,
            width: 320,
            height: 180,
            time: 0.0,
            check_finite: false,
            settings: GBufferSettings::default(),
            headlight: true,
            all_features: false,
        }
    }
}

/// Time spent getting a pack to the screen, by step.
#[derive(Debug, Clone, Copy, Default)]
pub struct LoadTimings {
    /// open + mmap
    pub map: Duration,
    /// the content hash (blake3 over every byte of the archive); `None` when it was skipped
    /// (`--no-verify-hash`)
    pub hash: Option<Duration>,
    /// header, bytecheck validation, reference and range checks
    pub validate: Duration,
    /// scene setup and GPU upload of meshes, textures, materials (until the GPU finished)
    pub upload: Duration,
    /// first frame: pipelines compiled on first use, rendered and read back
    pub first_frame: Duration,
    /// the part of `first_frame` spent creating shader modules and pipelines
    /// ([`ShaderLibrary::creation_time`])
    pub pipelines: Duration,
}

impl LoadTimings {
    /// map + hash + validate + upload + first frame.
    pub fn total(&self) -> Duration {
        self.open() + self.upload + self.first_frame
    }

    /// map + hash + validate: the pack opened.
    pub fn open(&self) -> Duration {
        self.map + self.hash.unwrap_or_default() + self.validate
    }
}

/// Resident memory around a load (`None` where `/proc/self/status` cannot be read).
#[derive(Debug, Clone, Copy, Default)]
pub struct LoadMemory {
    /// Resident memory just before the pack was opened (the GPU context exists): the baseline.
    pub before_open: Option<MemorySample>,
    /// After the frame was read back; its `peak` is the process's peak so far (`VmHWM`).
    pub after_frame: Option<MemorySample>,
}

impl LoadMemory {
    /// Peak resident memory of the process, in bytes.
    pub fn peak(&self) -> Option<u64> {
        self.after_frame.map(|s| s.peak)
    }

    /// Resident memory before the pack was opened, in bytes.
    pub fn baseline(&self) -> Option<u64> {
        self.before_open.map(|s| s.rss)
    }
}

/// The result of one headless frame.
#[derive(Debug, Clone)]
pub struct RenderReport {
    /// "name (backend, device type, driver …)".
    pub adapter: String,
    /// The adapter as wgpu describes it (name, backend, device type, driver).
    pub adapter_info: wgpu::AdapterInfo,
    /// One line per optional feature ([`Capabilities::report`](crate::Capabilities::report)).
    pub capabilities: String,
    /// Every optional feature: (name, granted, what the player does without it).
    pub features: Vec<(&'static str, bool, &'static str)>,
    /// The pack's cache key (the blake3 hash that names `<scene>-<key>.pack`), hex.
    pub cache_key: String,
    /// The scene camera rendered from (index, name); `None`: the framing camera.
    pub camera: Option<(usize, String)>,
    pub technique: Technique,
    pub counters: Counters,
    pub passes: Vec<PassTiming>,
    pub target_bytes: u64,
    pub uploaded_bytes: u64,
    pub load: LoadTimings,
    /// Resident memory before the pack was opened and the peak (filled by
    /// [`Headless::render`]; `before_open` is `None` for [`Headless::render_pack`]).
    pub memory: LoadMemory,
    pub image: Image,
    /// What the scene's upload warned about.
    pub warnings: Vec<String>,
    /// The precision settings the renderer used, after clamping and fallbacks (`None` for a
    /// technique without them).
    pub settings_used: Option<GBufferSettings>,
    /// Why `settings_used` differs from the settings asked for, one line each.
    pub fallbacks: Vec<String>,
    /// NaN or infinite HDR channels, when `HeadlessOptions::check_finite` asked.
    pub nonfinite: Option<usize>,
    /// The scene was lit by docs/SHADING.md's headlight (it has no light of its own).
    pub headlight: bool,
    /// The light grid's counters (tiled and clustered techniques).
    pub grid: Option<crate::renderer::light_grid::GridCounters>,
    /// The passes the frame recorded, in order ([`crate::renderer::plan`]).
    pub passes_recorded: Vec<&'static str>,
    /// The passes it skipped because they had nothing to do, and why.
    pub skipped: Vec<crate::renderer::plan::Skipped>,
    /// Every shader variant compiled for the frame (the session's library starts empty for
    /// each render), sorted: `file[DEFINE,…]`.
    pub shader_variants: Vec<String>,
}

/// How the player announces the headlight, in every command and the window.
pub const HEADLIGHT_NOTE: &str = "the scene has no point, spot or directional light: lit by a headlight along the view (--no-headlight turns it off)";

impl RenderReport {
    /// The report as `player render` prints it: the adapter (and, when `verbose`, every
    /// optional feature; otherwise only the missing ones), the renderer, camera and the
    /// precision settings it used (only those the technique uses), the counters, memory and
    /// GPU pass timings.
    pub fn text(&self, verbose: bool) -> String {
        let mut s = format!("adapter: {}\n", self.adapter);
        if verbose {
            s += &self.capabilities;
        } else {
            for (name, _, without) in self.features.iter().filter(|f| !f.1) {
                s += &format!("  feature {name} missing: {without}\n");
            }
        }
        s += &format!("renderer: {}\n", self.technique);
        s += &match &self.camera {
            Some((i, name)) => format!("camera: {i} {name:?}\n"),
            None => "camera: framing the scene\n".to_string(),
        };
        if let Some(line) = self.settings_line() {
            s += &format!("settings: {line}\n");
        }
        if self.headlight {
            s += &format!("lighting: {HEADLIGHT_NOTE}\n");
        }
        s += &format!("counters: {}\n", self.counters.line());
        s += &format!("passes: {}\n", self.passes_recorded.join(", "));
        if !self.skipped.is_empty() {
            let list: Vec<String> = self
                .skipped
                .iter()
                .map(|k| format!("{} ({})", k.pass, k.why))
                .collect();
            s += &format!(
                "skipped: {}: {}\n",
                shadelab_format::count(self.skipped.len() as u64, "pass", "passes"),
                list.join(", ")
            );
        }
        s += &format!("shader variants compiled: {}\n", self.shader_variants.len());
        if let Some(g) = &self.grid {
            s += &format!("light grid: {}\n", g.line());
        }
        s += &format!(
            "render targets: {}; uploaded from the pack: {}\n",
            shadelab_format::size(self.target_bytes),
            shadelab_format::size(self.uploaded_bytes)
        );
        if self.passes.is_empty() {
            s += "GPU pass timings: unavailable (no TIMESTAMP_QUERY)\n";
        } else {
            s += "GPU pass timings:\n";
            for p in &self.passes {
                s += &format!("  {:<20} {:>9.3} ms", p.name, p.gpu_ms);
                if let Some(st) = p.stats {
                    s += &format!(
                        "  ({} vertex, {} primitives, {} fragment invocations)",
                        st.vertex_invocations, st.clipper_primitives_out, st.fragment_invocations
                    );
                }
                s.push('\n');
            }
        }
        s
    }
}

impl RenderReport {
    /// The precision settings used, only those the technique uses; `None` for a technique
    /// that uses none.
    pub fn settings_line(&self) -> Option<String> {
        let used = self.settings_used?;
        SettingsUse::of(self.technique).line(&used)
    }

    /// `player render --json`: the report as one object. `scene` names the scene, `pack` and
    /// `cache_key` the pack it came from, `image` the file written (`null` when none);
    /// `settings` holds only the settings the technique uses, as used (after fallbacks);
    /// times in milliseconds, sizes in bytes.
    pub fn to_json(
        &self,
        pack: &Path,
        image: Option<&Path>,
        options: &HeadlessOptions,
    ) -> serde_json::Value {
        let i = &self.adapter_info;
        let c = &self.counters;
        let passes: Vec<serde_json::Value> = self
            .passes
            .iter()
            .map(|p| {
                let mut v = serde_json::json!({ "name": p.name, "gpu_ms": p.gpu_ms });
                if let Some(st) = p.stats {
                    v["vertex_invocations"] = st.vertex_invocations.into();
                    v["primitives"] = st.clipper_primitives_out.into();
                    v["fragment_invocations"] = st.fragment_invocations.into();
                }
                v
            })
            .collect();
        let settings = match &self.settings_used {
            Some(used) => SettingsUse::of(self.technique).to_json(used),
            None => serde_json::json!({}),
        };
        serde_json::json!({
            "scene": crate::cook::scene_name(pack),
            "pack": pack.display().to_string(),
            "cache_key": self.cache_key,
            "adapter": {
                "name": i.name,
                "backend": format!("{:?}", i.backend),
                "device_type": format!("{:?}", i.device_type),
                "driver": i.driver,
                "driver_info": i.driver_info,
            },
            "features": self.features.iter().map(|(name, granted, without)| serde_json::json!({
                "name": name,
                "available": granted,
                "without_it": without,
            })).collect::<Vec<_>>(),
            "renderer": self.technique.name(),
            "camera": match &self.camera {
                Some((index, name)) => serde_json::json!({ "index": index, "name": name }),
                None => serde_json::json!("frame"),
            },
            "width": self.image.width,
            "height": self.image.height,
            "time_s": options.time,
            "settings": settings,
            "headlight": self.headlight,
            "counters": {
                "instances_total": c.instances_total,
                "instances_visible": c.instances_visible,
                "draw_calls": c.draw_calls,
                "triangles": c.triangles,
                "vertices": c.vertices,
                "lights_total": c.lights_total,
                "lights_in_view": c.lights_in_view,
            },
            "passes": passes,
            "passes_recorded": self.passes_recorded,
            "passes_skipped": self.skipped.iter().map(|k| serde_json::json!({
                "pass": k.pass,
                "why": k.why,
            })).collect::<Vec<_>>(),
            "shader_variants": self.shader_variants,
            "gpu_ms_total": self.passes.iter().map(|p| p.gpu_ms).sum::<f64>(),
            "render_target_bytes": self.target_bytes,
            "uploaded_bytes": self.uploaded_bytes,
            "image": image.map(|p| p.display().to_string()),
            "warnings": self.warnings,
            "fallbacks": self.fallbacks,
        })
    }

    /// `player PACK --measure-load`: the load timings and memory of the pack at `path`, as text.
    pub fn load_text(&self, path: &Path) -> String {
        let ms = |d: Duration| d.as_secs_f64() * 1e3;
        let bytes = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
        let l = self.load;
        let hash = match l.hash {
            Some(h) => {
                let rate = if h.as_secs_f64() > 0.0 {
                    format!(", {:.2} GB/s", bytes as f64 / h.as_secs_f64() / 1e9)
                } else {
                    String::new()
                };
                format!("hash {:.3} ms{rate}", ms(h))
            }
            None => "hash skipped: --no-verify-hash".to_string(),
        };
        let mut s = format!(
            "adapter: {}\npack: {} ({})\n  open + validate  {:>9.3} ms  (map {:.3} ms, {hash}, validate {:.3} ms)\n  upload           {:>9.3} ms  ({} to the GPU)\n  first frame      {:>9.3} ms  ({}×{}, {}; of which shader modules and pipelines {:.3} ms)\n  total            {:>9.3} ms\n",
            self.adapter,
            path.display(),
            shadelab_format::size(bytes),
            ms(l.open()),
            ms(l.map),
            ms(l.validate),
            ms(l.upload),
            shadelab_format::size(self.uploaded_bytes),
            ms(l.first_frame),
            self.image.width,
            self.image.height,
            self.technique,
            ms(l.pipelines),
            ms(l.total()),
        );
        match (self.memory.baseline(), self.memory.peak()) {
            (Some(base), Some(peak)) => {
                s += &format!(
                    "  peak RSS         {:>9.1} MiB (before the pack was opened {:.1} MiB; above that {:.1} MiB",
                    memory::mib(peak),
                    memory::mib(base),
                    memory::mib(peak.saturating_sub(base)),
                );
                if bytes > 0 {
                    s += &format!(
                        " = {:.2}× the pack",
                        peak.saturating_sub(base) as f64 / bytes as f64
                    );
                }
                s += ")\n";
            }
            _ => s += "  peak RSS         unavailable (no /proc/self/status)\n",
        }
        s
    }

    /// `player PACK --measure-load --json`: the same as [`load_text`](Self::load_text), as
    /// one JSON object (times in milliseconds, sizes in bytes, `null` where unavailable;
    /// `hash_ms` is `null` and `hash_verified` false with `--no-verify-hash`).
    pub fn load_json(&self, path: &Path) -> serde_json::Value {
        let ms = |d: Duration| d.as_secs_f64() * 1e3;
        let bytes = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
        let l = self.load;
        let (base, peak) = (self.memory.baseline(), self.memory.peak());
        let ratio = match (base, peak) {
            (Some(b), Some(p)) if bytes > 0 => Some(p.saturating_sub(b) as f64 / bytes as f64),
            _ => None,
        };
        serde_json::json!({
            "adapter": self.adapter,
            "pack": path.display().to_string(),
            "pack_bytes": bytes,
            "renderer": self.technique.name(),
            "width": self.image.width,
            "height": self.image.height,
            "map_ms": ms(l.map),
            "hash_ms": l.hash.map(ms),
            "hash_verified": l.hash.is_some(),
            "validate_ms": ms(l.validate),
            "upload_ms": ms(l.upload),
            "uploaded_bytes": self.uploaded_bytes,
            "first_frame_ms": ms(l.first_frame),
            "pipelines_ms": ms(l.pipelines),
            "frame_ms": ms(l.first_frame.saturating_sub(l.pipelines)),
            "total_ms": ms(l.total()),
            "baseline_rss_bytes": base,
            "peak_rss_bytes": peak,
            "rss_above_baseline_per_pack_byte": ratio,
            "memory_before_open": self.memory.before_open.map(sample_json),
            "memory_after_frame": self.memory.after_frame.map(sample_json),
        })
    }
}

/// A memory sample as JSON (bytes).
fn sample_json(s: MemorySample) -> serde_json::Value {
    serde_json::json!({
        "rss": s.rss,
        "peak": s.peak,
        "anon": s.anon,
        "file": s.file,
        "shmem": s.shmem,
    })
}

/// Copies a whole single-mip 2D texture to memory (blocking), rows tightly packed.
pub fn read_texture(ctx: &GpuContext, texture: &wgpu::Texture) -> Result<Vec<u8>, PlayerError> {
    let (width, height) = (texture.width(), texture.height());
    let bpp = texture
        .format()
        .block_copy_size(Some(wgpu::TextureAspect::All))
        .ok_or_else(|| {
            PlayerError::Readback(format!("{:?} cannot be read back", texture.format()))
        })?;
    let row = width * bpp;
    let padded_row = row.next_multiple_of(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT);
    let readback = ctx.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("texture readback"),
        size: padded_row as u64 * height as u64,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let mut encoder = ctx
        .device
        .create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("texture readback"),
        });
    encoder.copy_texture_to_buffer(
        wgpu::TexelCopyTextureInfo {
            texture,
            mip_level: 0,
            origin: wgpu::Origin3d::ZERO,
            aspect: wgpu::TextureAspect::All,
        },
        wgpu::TexelCopyBufferInfo {
            buffer: &readback,
            layout: wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(padded_row),
                rows_per_image: Some(height),
            },
        },
        wgpu::Extent3d {
            width,
            height,
            depth_or_array_layers: 1,
        },
    );
    ctx.queue.submit([encoder.finish()]);
    let (tx, rx) = std::sync::mpsc::channel();
    readback.map_async(wgpu::MapMode::Read, .., move |r| {
        let _ = tx.send(r);
    });
    ctx.wait();
    match rx.recv() {
        Ok(Ok(())) => {}
        Ok(Err(e)) => return Err(PlayerError::Readback(e.to_string())),
        Err(e) => return Err(PlayerError::Readback(e.to_string())),
    }
    let mut out = Vec::with_capacity((row * height) as usize);
    {
        let data = readback
            .get_mapped_range(..)
            .map_err(|e| PlayerError::Readback(e.to_string()))?;
        for r in data.chunks(padded_row as usize).take(height as usize) {
            out.extend_from_slice(&r[..row as usize]);
        }
    }
    readback.unmap();
    ctx.check_errors()?;
    Ok(out)
}

/// Number of NaN or infinite channels in an `Rgba16Float` texture.
pub fn count_nonfinite_f16(
    ctx: &GpuContext,
    texture: &wgpu::Texture,
) -> Result<usize, PlayerError> {
    let bytes = read_texture(ctx, texture)?;
    Ok(bytes
        .chunks_exact(2)
        .filter(|h| u16::from_le_bytes([h[0], h[1]]) & 0x7C00 == 0x7C00)
        .count())
}

/// An offscreen output texture.
pub struct Offscreen {
    pub texture: wgpu::Texture,
    pub view: wgpu::TextureView,
}

impl Offscreen {
    pub fn new(ctx: &GpuContext, width: u32, height: u32) -> Offscreen {
        let target =
            RenderTarget::new(&ctx.device, "headless output", width, height, OUTPUT_FORMAT);
        Offscreen {
            texture: target.texture,
            view: target.view,
        }
    }

    /// Copies the output to memory (blocking).
    pub fn read(&self, ctx: &GpuContext) -> Result<Image, PlayerError> {
        Ok(Image {
            width: self.texture.width(),
            height: self.texture.height(),
            rgba: read_texture(ctx, &self.texture)?,
        })
    }
}

/// The view `camera` chooses of `scene` (an index, as `Some(0)`, or a [`CameraChoice`]), or
/// an error naming the file and listing the scene's cameras when it names none of them.
pub fn select_view(
    path: &Path,
    scene: &Scene,
    camera: impl Into<CameraChoice>,
    aspect: f32,
) -> Result<View, PlayerError> {
    Ok(camera.into().view(path, scene, aspect)?)
}

/// A headless rendering session: one GPU context, any number of packs and frames.
pub struct Headless {
    ctx: GpuContext,
}

/// A pack's scene, animated to the frame's time and uploaded.
struct Uploaded {
    scene: Scene,
    gpu: GpuScene,
    /// Scene setup and upload, until the GPU finished.
    time: Duration,
}

/// One rendered frame, before it becomes a report.
struct Rendered {
    renderer: Box<dyn Renderer>,
    /// The scene camera (index, name); `None`: the framing camera.
    camera: Option<(usize, String)>,
    counters: Counters,
    passes: Vec<PassTiming>,
    image: Image,
    /// Pipelines compiled on first use, rendered and read back.
    time: Duration,
    /// The part of `time` spent creating shader modules and pipelines.
    pipelines: Duration,
    shader_variants: Vec<String>,
}

impl Headless {
    /// A session on a headless context of its own.
    pub fn new() -> Result<Headless, PlayerError> {
        Headless::new_with(&GpuOptions::default())
    }

    /// A session on a headless context of its own, on the backend and adapter `gpu` choose.
    pub fn new_with(gpu: &GpuOptions) -> Result<Headless, PlayerError> {
        let ctx = GpuContext::headless_with(gpu)?;
        memory::trace("gpu context");
        Ok(Headless::with_context(ctx))
    }

    /// A session on `ctx`.
    pub fn with_context(ctx: GpuContext) -> Headless {
        Headless { ctx }
    }

    pub fn context(&self) -> &GpuContext {
        &self.ctx
    }

    /// Opens `path` and renders one frame.
    pub fn render(
        &self,
        path: &Path,
        options: &HeadlessOptions,
    ) -> Result<RenderReport, PlayerError> {
        self.render_steps(path, options, &|_| {})
    }

    /// [`render`](Self::render), calling `step` as each step begins ("open and upload",
    /// "frame 1280x720, forward", "read back"), for progress.
    pub fn render_steps(
        &self,
        path: &Path,
        options: &HeadlessOptions,
        step: &dyn Fn(&str),
    ) -> Result<RenderReport, PlayerError> {
        memory::trace("before open");
        let before_open = memory::sample();
        step("open and upload");
        let pack = PackFile::open(path)?;
        memory::trace("opened");
        let mut uploaded = self.upload(&pack, options)?;
        let frame = self.render_frame(&pack, &mut uploaded, options, step)?;
        let mut report = self.report(&pack, &uploaded, frame, options)?;
        report.memory.before_open = before_open;
        Ok(report)
    }

    /// `player render`: renders one frame of `path` and writes it to `out` as a PNG.
    pub fn render_to_file(
        &self,
        path: &Path,
        options: &HeadlessOptions,
        out: &Path,
    ) -> Result<RenderReport, PlayerError> {
        self.render_to_file_steps(path, options, out, &|_| {})
    }

    /// [`render_to_file`](Self::render_to_file) with the steps of
    /// [`render_steps`](Self::render_steps), then "write PNG".
    pub fn render_to_file_steps(
        &self,
        path: &Path,
        options: &HeadlessOptions,
        out: &Path,
        step: &dyn Fn(&str),
    ) -> Result<RenderReport, PlayerError> {
        let report = self.render_steps(path, options, step)?;
        step("write PNG");
        report
            .image
            .save_png(out)
            .map_err(|cause| PlayerError::WriteImage {
                path: out.to_path_buf(),
                cause,
            })?;
        Ok(report)
    }

    /// Renders one frame of an opened pack: upload, then the frame, then the report.
    pub fn render_pack(
        &self,
        pack: &PackFile,
        options: &HeadlessOptions,
    ) -> Result<RenderReport, PlayerError> {
        let mut uploaded = self.upload(pack, options)?;
        let frame = self.render_frame(pack, &mut uploaded, options, &|_| {})?;
        self.report(pack, &uploaded, frame, options)
    }

    /// Reads the scene, animates it to `time` and uploads it (waiting for the GPU).
    fn upload(&self, pack: &PackFile, options: &HeadlessOptions) -> Result<Uploaded, PlayerError> {
        let t0 = Instant::now();
        let mut scene = Scene::from_pack(pack.pack());
        scene.headlight = options.headlight;
        scene.update(options.time);
        memory::trace("scene read");
        let mut gpu = GpuScene::from_file(&self.ctx, pack, &scene);
        gpu.all_features = options.all_features;
        memory::trace("uploads submitted");
        self.ctx.wait();
        memory::trace("uploads finished");
        self.ctx.check_errors()?;
        Ok(Uploaded {
            scene,
            gpu,
            time: t0.elapsed(),
        })
    }

    /// Builds the renderer and renders the frame into an offscreen image, read back.
    fn render_frame(
        &self,
        pack: &PackFile,
        up: &mut Uploaded,
        options: &HeadlessOptions,
        step: &dyn Fn(&str),
    ) -> Result<Rendered, PlayerError> {
        let ctx = &self.ctx;
        let (w, h) = (options.width.max(1), options.height.max(1));
        let t1 = Instant::now();
        let view = options
            .camera
            .view(pack.path(), &up.scene, w as f32 / h as f32)?;
        let camera = options
            .camera
            .index(pack.path(), &up.scene)?
            .map(|i| (i, up.scene.cameras[i].name.clone()));
        step(&format!("frame {w}x{h}, {}", options.technique));
        let mut shaders = ShaderLibrary::new();
        let mut renderer = options
            .technique
            .build(ctx, &up.gpu, w, h, &options.settings);
        memory::trace("renderer built");
        let view_asked = options.settings.grid.debug_view;
        if view_asked != crate::renderer::settings::DebugView::None
            && !renderer.debug_views().contains(&view_asked)
        {
            return Err(PlayerError::NoDebugView {
                view: view_asked,
                technique: options.technique,
            });
        }
        let frame = up
            .gpu
            .prepare(ctx, &up.scene, &view, w, h, options.time as f32);
        let out = Offscreen::new(ctx, w, h);
        let passes = renderer.render(
            ctx,
            &mut shaders,
            &FrameInputs {
                scene: &up.gpu,
                frame: &frame,
                output: &out.view,
                output_format: OUTPUT_FORMAT,
                wait_for_timings: true,
            },
        )?;
        memory::trace("frame rendered");
        step("read back");
        let image = out.read(ctx)?;
        let time = t1.elapsed();
        memory::trace("frame read back");
        Ok(Rendered {
            renderer,
            camera,
            counters: frame.counters,
            passes,
            image,
            time,
            pipelines: shaders.creation_time(),
            shader_variants: shaders
                .compiled_keys()
                .iter()
                .map(|k| k.to_string())
                .collect(),
        })
    }

    /// The report of a rendered frame (counting non-finite HDR values when asked).
    fn report(
        &self,
        pack: &PackFile,
        up: &Uploaded,
        frame: Rendered,
        options: &HeadlessOptions,
    ) -> Result<RenderReport, PlayerError> {
        let ctx = &self.ctx;
        let nonfinite = match (options.check_finite, frame.renderer.hdr_color()) {
            (true, Some(t)) => Some(count_nonfinite_f16(ctx, t)?),
            _ => None,
        };
        Ok(RenderReport {
            adapter: ctx.describe(),
            adapter_info: ctx.info.clone(),
            capabilities: ctx.caps.report(),
            features: ctx.caps.optional(),
            cache_key: pack
                .pack()
                .source_hash
                .iter()
                .map(|b| format!("{b:02x}"))
                .collect(),
            camera: frame.camera,
            technique: options.technique,
            counters: frame.counters,
            passes: frame.passes,
            target_bytes: frame.renderer.target_bytes(),
            uploaded_bytes: up.gpu.uploaded_bytes,
            load: LoadTimings {
                map: pack.timings.map,
                hash: pack.timings.hash,
                validate: pack.timings.validate,
                upload: up.time,
                first_frame: frame.time,
                pipelines: frame.pipelines,
            },
            memory: LoadMemory {
                before_open: None,
                after_frame: memory::sample(),
            },
            image: frame.image,
            warnings: up.gpu.warnings.clone(),
            headlight: up.scene.has_headlight(),
            settings_used: frame.renderer.settings_used().copied(),
            fallbacks: frame.renderer.fallbacks().to_vec(),
            nonfinite,
            grid: frame.renderer.grid_counters(),
            passes_recorded: frame
                .renderer
                .last_plan()
                .map(|p| p.pass_names())
                .unwrap_or_default(),
            skipped: frame
                .renderer
                .last_plan()
                .map(|p| p.skipped.clone())
                .unwrap_or_default(),
            shader_variants: frame.shader_variants,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reference::{FlatScene, RefLight};
    use crate::test_output::assert_close;
    use glam::DVec3;

    #[test]
    fn sizes_parse() {
        assert_eq!(parse_size("320x180").unwrap(), (320, 180));
        assert!(parse_size("0x10").is_err());
        assert!(parse_size("big").is_err());
        assert!(parse_size("10x").is_err());
    }

    fn render_flat(
        session: &Headless,
        scene: &FlatScene,
        name: &str,
        technique: Technique,
    ) -> Image {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(format!("{name}.pack"));
        std::fs::write(&path, shadelab_format::to_bytes(&scene.to_pack()).unwrap()).unwrap();
        let options = HeadlessOptions {
            technique,
            check_finite: true,
            ..HeadlessOptions::default()
        };
        let report = session.render(&path, &options).unwrap();
        assert_eq!(
            report.nonfinite,
            Some(0),
            "{name} {technique}: non-finite HDR values"
        );
        assert_eq!(report.counters.instances_visible, 1);
        assert_eq!(report.counters.draw_calls, 1);
        report.image
    }

    /// The hand-built analytic pack against the float64 reference, for every exact technique ([`Technique::is_exact`]); the same at 100 km, with a light 1 mm above
    /// the floor, with a normal map, with spot and directional lights, and with 1 024 lights
    /// on one object. (The same scenes through the cooker: tests/render_analytic.rs.)
    #[test]
    fn analytic_scene_matches_the_reference() {
        let session = Headless::new().expect("a GPU adapter (lavapipe in CI)");
        let base = FlatScene::analytic();
        let far = base.moved(DVec3::new(100_000.0, 0.0, -100_000.0));
        let mapped = FlatScene::analytic_normal_mapped();
        let kinds = FlatScene::analytic_spot_directional();
        let many = FlatScene::analytic_many_lights(32);
        let mut touching = base.clone();
        touching.lights.push(RefLight::point(
            DVec3::new(1.0, 0.001, -3.0),
            [1.0, 1.0, 1.0],
            1.0,
            0.0,
            4.0,
        ));
        for (name, scene) in [
            ("analytic", &base),
            ("analytic_100km", &far),
            ("analytic_1mm", &touching),
            ("analytic_normal_mapped", &mapped),
            ("analytic_spot_directional", &kinds),
            ("analytic_1024_lights", &many),
        ] {
            let expected = scene.render(320, 180);
            for t in Technique::ALL.into_iter().filter(|t| t.is_exact()) {
                let actual = render_flat(&session, scene, name, t);
                assert_close(&format!("runtime_{name}_{t}"), &actual, &expected, 1.0, 2);
            }
        }
    }
}
