//! The sweep: for each scene, technique and light count, generate the lights, render warm-up
//! frames until the frame time settles, then measure frames ([`Bench::run`]).
//!
//! - The pack is opened and uploaded once per scene; a renderer (and its shader library) is
//!   built once per scene and technique and reused across light counts, so shader and
//!   pipeline creation is paid, and reported ([`Row::pipeline_ms`]), in the first row of each
//!   technique; later rows reuse the pipelines.
//! - One frame: place the lights (`--animate`), cull and build the draw list
//!   ([`GpuScene::prepare`]), record and submit the technique's passes, wait for the GPU and
//!   read the timestamp queries back. CPU time runs from the start to the submission
//!   ([`GpuProfiler::submitted_at`](crate::renderer::GpuProfiler::submitted_at)); wall time to
//!   the finished GPU work (one frame in flight); GPU time is the sum of the passes' timestamp
//!   intervals.
//! - Warm-up ends when the median wall time of the last five frames is within 5 % of the
//!   median of the five before, after at least `warmup` frames; it gives up (and the row says
//!   `settled = false`) after 30 frames or 20 s.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use indicatif::ProgressBar;

use super::lights::{GridOptions, LightGrid};
use super::results::{median, BenchReport, Context, PassSummary, Row, Summary, SCHEMA_VERSION};
use crate::cook::{self, CookError};
use crate::cull::Counters;
use crate::gpu::GpuContext;
use crate::headless::{select_view, Offscreen, PlayerError, OUTPUT_FORMAT};
use crate::image::Image;
use crate::pack::PackFile;
use crate::renderer::{
    FrameInputs, GBufferSettings, GpuScene, PassTiming, RenderError, Renderer, Technique,
};
use crate::scene::{LightKind, Scene, SceneLight};
use crate::shaders::ShaderLibrary;

/// Why a benchmark could not run.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    #[error(transparent)]
    Player(#[from] PlayerError),
    #[error(transparent)]
    Render(#[from] RenderError),
    #[error(transparent)]
    Cook(#[from] CookError),
    #[error("{path}: {cause}")]
    Io {
        path: PathBuf,
        cause: std::io::Error,
    },
    #[error("{0}")]
    Invalid(String),
}

/// What to sweep and how long to measure.
#[derive(Debug, Clone, PartialEq)]
pub struct BenchOptions {
    pub techniques: Vec<Technique>,
    /// Generated light counts, in the order swept (0: the scene's own lights only).
    pub lights: Vec<u32>,
    /// Radius of the generated lights; `None`: `radius_per_spacing` × the grid's largest
    /// spacing.
    pub radius: Option<f64>,
    /// ½ for the sweep (the original engine's rule); `--accuracy` uses 4 (see its module doc).
    pub radius_per_spacing: f64,
    pub width: u32,
    pub height: u32,
    /// Measured frames per row.
    pub frames: u32,
    /// Warm-up: at least this many frames, then until the frame time settles.
    pub warmup: u32,
    /// Frames compared per window of the settling rule (5; 2 with `--quick`).
    pub settle_window: usize,
    /// The warm-up's caps.
    pub max_warmup_frames: u32,
    pub max_warmup_time: Duration,
    pub camera: crate::cli::CameraChoice,
    pub jitter: bool,
    pub animate: bool,
    /// Keep the scene's own point, spot and directional lights beside the generated ones
    /// (its ambient light is always kept).
    pub keep_scene_lights: bool,
    /// The deferred techniques' precision settings.
    pub settings: GBufferSettings,
}

impl Default for BenchOptions {
    fn default() -> Self {
        BenchOptions {
            techniques: Technique::ALL.to_vec(),
            lights: vec![1, 4, 16, 64, 256],
            radius: None,
            radius_per_spacing: 0.5,
            width: 640,
            height: 360,
            frames: 10,
            warmup: 3,
            settle_window: 5,
            max_warmup_frames: 30,
            max_warmup_time: Duration::from_secs(20),
            camera: crate::cli::CameraChoice::Default,
            jitter: false,
            animate: false,
            keep_scene_lights: false,
            settings: GBufferSettings::default(),
        }
    }
}

impl BenchOptions {
    /// `--quick`: few frames and a short settling rule (the CI run and the main command).
    pub fn quick(mut self) -> BenchOptions {
        self.frames = self.frames.min(3);
        self.warmup = self.warmup.min(1);
        self.settle_window = 2;
        self.max_warmup_frames = self.max_warmup_frames.min(6);
        self.max_warmup_time = self.max_warmup_time.min(Duration::from_secs(5));
        self
    }

    /// The options as JSON, for the report's `settings`.
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({
            "techniques": self.techniques.iter().map(|t| t.name()).collect::<Vec<_>>(),
            "lights": self.lights,
            "radius_m": self.radius,
            "radius_per_spacing": self.radius_per_spacing,
            "size": format!("{}x{}", self.width, self.height),
            "frames": self.frames,
            "warmup": self.warmup,
            "settle_window": self.settle_window,
            "max_warmup_frames": self.max_warmup_frames,
            "max_warmup_s": self.max_warmup_time.as_secs_f64(),
            "camera": self.camera.to_json(),
            "jitter": self.jitter,
            "animate": self.animate,
            "scene_lights": if self.keep_scene_lights { "kept" } else { "replaced" },
            "gbuffer_normals": self.settings.normal_encoding.to_string(),
            "light_buffers": self.settings.light_format.to_string(),
            "inferred_scale": self.settings.inferred_scale,
            "cluster_tile": self.settings.grid.tile_size,
            "cluster_slices": self.settings.grid.slices,
            "cluster_budget": self.settings.grid.cluster_budget,
            "depth_prepass": self.settings.grid.depth_prepass,
        })
    }
}

/// A scene to measure: its pack and, when known, the `.dae` it was cooked from (needed to
/// cook it again with uncompressed textures for `--accuracy`).
#[derive(Debug, Clone, PartialEq)]
pub struct BenchScene {
    pub pack: PathBuf,
    pub source: Option<PathBuf>,
}

/// The scenes of `paths` (packs, `.dae` files, folders), cooking what is not a pack into
/// `cache` with the cooker executable.
pub fn scenes_for(paths: &[PathBuf], cache: &Path) -> Result<Vec<BenchScene>, BenchError> {
    let mut scenes = Vec::new();
    for p in paths {
        if cook::is_pack(p) {
            if !p.is_file() {
                return Err(CookError::Missing(p.clone()).into());
            }
            scenes.push(BenchScene {
                pack: p.clone(),
                source: None,
            });
            continue;
        }
        cook::cook(p, cache)?;
        for dae in cook::find_dae(p)? {
            if let Some(pack) = cook::pack_for(&dae, cache) {
                scenes.push(BenchScene {
                    pack,
                    source: Some(dae),
                });
            }
        }
    }
    Ok(scenes)
}

/// One frame's measurements.
#[derive(Debug, Clone)]
pub(crate) struct Sample {
    pub wall_ms: f64,
    pub cpu_ms: f64,
    pub gpu_ms: f64,
    pub passes: Vec<PassTiming>,
    pub counters: Counters,
}

/// A row's frames.
pub(crate) struct Measured {
    pub samples: Vec<Sample>,
    pub warmup_frames: u32,
    pub settled: bool,
    pub first_frame_ms: f64,
    pub pipeline_ms: f64,
    /// The last frame, read back (when asked).
    pub image: Option<Image>,
}

impl Measured {
    pub fn summary(&self, f: impl Fn(&Sample) -> f64) -> Summary {
        Summary::of(&self.samples.iter().map(f).collect::<Vec<_>>())
    }

    /// Per pass name (summed when a frame records a name twice), in first-recorded order.
    fn passes(&self) -> Vec<PassSummary> {
        let mut names: Vec<&'static str> = Vec::new();
        for s in &self.samples {
            for p in &s.passes {
                if !names.contains(&p.name) {
                    names.push(p.name);
                }
            }
        }
        names
            .into_iter()
            .map(|name| {
                let per_frame = |f: &dyn Fn(&PassTiming) -> f64| -> Vec<f64> {
                    self.samples
                        .iter()
                        .map(|s| s.passes.iter().filter(|p| p.name == name).map(f).sum())
                        .collect()
                };
                let stat = |f: &dyn Fn(&PassTiming) -> Option<u64>| -> Option<u64> {
                    let last = self.samples.last()?;
                    let v: Vec<u64> = last
                        .passes
                        .iter()
                        .filter(|p| p.name == name)
                        .map(f)
                        .collect::<Option<Vec<u64>>>()?;
                    (!v.is_empty()).then(|| v.iter().sum())
                };
                PassSummary {
                    name: name.to_string(),
                    gpu_ms: Summary::of(&per_frame(&|p| p.gpu_ms)),
                    vertex_invocations: stat(&|p| p.stats.map(|s| s.vertex_invocations)),
                    fragment_invocations: stat(&|p| p.stats.map(|s| s.fragment_invocations)),
                }
            })
            .collect()
    }
}

/// The state of one scene being measured.
pub(crate) struct SceneRun {
    pub name: String,
    pub scene: Scene,
    pub gpu: GpuScene,
    /// The scene's lights as the pack has them.
    pub own_lights: Vec<SceneLight>,
    pub grid: Option<LightGrid>,
    pub out: Offscreen,
    pub view: crate::camera::View,
}

impl SceneRun {
    /// Opens and uploads a pack for frames of `width` × `height` from `camera`.
    pub fn open(
        ctx: &GpuContext,
        path: &Path,
        camera: &crate::cli::CameraChoice,
        width: u32,
        height: u32,
    ) -> Result<SceneRun, BenchError> {
        let pack = PackFile::open(path).map_err(PlayerError::from)?;
        let mut scene = Scene::from_pack(pack.pack());
        scene.update(0.0);
        let view = select_view(path, &scene, camera.clone(), width as f32 / height as f32)?;
        let gpu = GpuScene::new(ctx, pack.pack(), &scene);
        ctx.wait();
        ctx.check_errors().map_err(PlayerError::from)?;
        // The source's file stem (`boxfield` for boxfield.dae), else the pack's without its
        // cache key.
        let name = Path::new(&scene.name)
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .filter(|s| !s.is_empty())
            .unwrap_or_else(|| {
                let stem = path
                    .file_stem()
                    .map(|s| s.to_string_lossy().into_owned())
                    .unwrap_or_default();
                match stem.rsplit_once('-') {
                    Some((s, key)) if key.chars().all(|c| c.is_ascii_hexdigit()) => s.to_string(),
                    _ => stem,
                }
            });
        Ok(SceneRun {
            name,
            own_lights: scene.lights.clone(),
            scene,
            gpu,
            grid: None,
            out: Offscreen::new(ctx, width, height),
            view,
        })
    }

    /// Sets the scene's lights: `n` generated ones plus its ambient light, and its own
    /// others when `keep` says so. Returns the count of lights that are not ambient.
    pub fn set_lights(&mut self, n: u32, options: &BenchOptions) -> u32 {
        let grid = (n > 0).then(|| {
            LightGrid::new(
                &self.scene.instance_bounds(),
                n,
                GridOptions {
                    radius: options.radius,
                    radius_per_spacing: options.radius_per_spacing,
                    jitter: options.jitter,
                },
            )
        });
        let keep = options.keep_scene_lights || n == 0;
        let mut lights: Vec<SceneLight> = self
            .own_lights
            .iter()
            .filter(|l| keep || l.kind == LightKind::Ambient)
            .cloned()
            .collect();
        if let Some(g) = &grid {
            lights.extend(g.lights.iter().cloned());
        }
        self.scene.lights = lights;
        self.scene.place_lights();
        self.gpu.refresh_light_kinds(&self.scene);
        self.grid = grid;
        self.scene
            .lights
            .iter()
            .filter(|l| l.kind != LightKind::Ambient)
            .count() as u32
    }

    /// Moves the generated lights to their place at `time` (`--animate`).
    fn animate(&mut self, time: f64) {
        let Some(grid) = &self.grid else {
            return;
        };
        let first = self.scene.lights.len() - grid.lights.len();
        grid.animate(&mut self.scene.lights[first..], time);
        self.scene.place_lights();
    }

    /// Renders one frame with `renderer` and measures it.
    fn frame(
        &mut self,
        ctx: &GpuContext,
        renderer: &mut dyn Renderer,
        shaders: &mut ShaderLibrary,
        frame_index: u32,
        options: &BenchOptions,
    ) -> Result<Sample, BenchError> {
        let (w, h) = (self.out.texture.width(), self.out.texture.height());
        let t0 = Instant::now();
        // A simulated 60 Hz clock, so animated runs are the same every time.
        let time = frame_index as f64 / 60.0;
        if options.animate {
            self.animate(time);
        }
        let frame = self
            .gpu
            .prepare(ctx, &self.scene, &self.view, w, h, time as f32);
        let passes = renderer.render(
            ctx,
            shaders,
            &FrameInputs {
                scene: &self.gpu,
                frame: &frame,
                output: &self.out.view,
                output_format: OUTPUT_FORMAT,
                wait_for_timings: true,
            },
        )?;
        // Timings are read back only when the adapter has timestamps; wait either way.
        ctx.wait();
        let end = Instant::now();
        let submitted = renderer
            .profiler()
            .submitted_at()
            .filter(|s| *s >= t0 && *s <= end)
            .unwrap_or(end);
        let ms = |d: Duration| d.as_secs_f64() * 1e3;
        Ok(Sample {
            wall_ms: ms(end - t0),
            cpu_ms: ms(submitted - t0),
            gpu_ms: passes.iter().map(|p| p.gpu_ms).sum(),
            passes,
            counters: frame.counters,
        })
    }

    /// Warm-up until settled, then `options.frames` measured frames; reads the last frame
    /// back when `keep_image`.
    pub fn measure(
        &mut self,
        ctx: &GpuContext,
        renderer: &mut dyn Renderer,
        shaders: &mut ShaderLibrary,
        options: &BenchOptions,
        keep_image: bool,
    ) -> Result<Measured, BenchError> {
        let created_before = shaders.creation_time();
        let started = Instant::now();
        let window = options.settle_window.max(1);
        let mut warm: Vec<f64> = Vec::new();
        let mut settled = false;
        let mut index = 0;
        loop {
            let s = self.frame(ctx, renderer, shaders, index, options)?;
            index += 1;
            warm.push(s.wall_ms);
            let n = warm.len();
            if n >= options.warmup as usize && n >= 2 * window {
                let last = median(&warm[n - window..]);
                let before = median(&warm[n - 2 * window..n - window]);
                if (last - before).abs() <= 0.05 * before {
                    settled = true;
                    break;
                }
            }
            if n >= options.max_warmup_frames.max(1) as usize
                || (started.elapsed() >= options.max_warmup_time && n >= options.warmup as usize)
            {
                break;
            }
        }
        let pipeline_ms = (shaders.creation_time() - created_before).as_secs_f64() * 1e3;
        let mut samples = Vec::with_capacity(options.frames as usize);
        for _ in 0..options.frames.max(1) {
            samples.push(self.frame(ctx, renderer, shaders, index, options)?);
            index += 1;
        }
        ctx.check_errors().map_err(PlayerError::from)?;
        let image = if keep_image {
            Some(self.out.read(ctx)?)
        } else {
            None
        };
        Ok(Measured {
            samples,
            warmup_frames: warm.len() as u32,
            settled,
            first_frame_ms: warm.first().copied().unwrap_or(0.0),
            pipeline_ms,
            image,
        })
    }

    /// The row of a measured light count.
    pub fn row(
        &self,
        technique: Technique,
        lights: u32,
        renderer: &dyn Renderer,
        m: &Measured,
    ) -> Row {
        let last = m.samples.last();
        let counters = last.map(|s| s.counters).unwrap_or_default();
        let passes = m.passes();
        let sum = |f: fn(&PassSummary) -> Option<u64>| -> Option<u64> {
            passes.iter().map(f).sum::<Option<u64>>()
        };
        let frame_ms = m.summary(|s| s.wall_ms);
        let (buffer_bytes, texture_bytes) = self.gpu.memory_bytes();
        Row {
            scene: self.name.clone(),
            technique: technique.name().to_string(),
            lights,
            radius_m: self.grid.as_ref().map(|g| g.radius).unwrap_or(0.0),
            frames: m.samples.len() as u32,
            warmup_frames: m.warmup_frames,
            settled: m.settled,
            gpu_ms: m.summary(|s| s.gpu_ms),
            cpu_ms: m.summary(|s| s.cpu_ms),
            frame_ms,
            fragments_shaded: sum(|p| p.fragment_invocations).filter(|_| !passes.is_empty()),
            vertex_invocations: sum(|p| p.vertex_invocations).filter(|_| !passes.is_empty()),
            light_grid: renderer.grid_counters().map(Into::into),
            passes,
            pipeline_ms: m.pipeline_ms,
            first_frame_extra_ms: (m.first_frame_ms - frame_ms.median).max(0.0),
            instances_visible: counters.instances_visible,
            instances_total: counters.instances_total,
            draw_calls: counters.draw_calls,
            triangles: counters.triangles,
            vertices: counters.vertices,
            lights_in_view: counters.lights_in_view,
            target_bytes: renderer.target_bytes(),
            buffer_bytes,
            texture_bytes,
        }
    }
}

/// The run's context: commit, adapter, CPU threads, load average.
pub fn context(ctx: &GpuContext) -> Context {
    let i = &ctx.info;
    Context {
        commit: git_describe(),
        adapter: i.name.clone(),
        driver: i.driver.clone(),
        driver_info: i.driver_info.clone(),
        device_type: format!("{:?}", i.device_type),
        backend: format!("{:?}", i.backend),
        cpu_threads: std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1),
        load_average_start: load_average(),
        load_average_end: None,
        started_unix: std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_secs())
            .unwrap_or(0),
        command_line: std::env::args().collect(),
    }
}

/// The 1-minute load average (Linux).
pub fn load_average() -> Option<f64> {
    std::fs::read_to_string("/proc/loadavg")
        .ok()?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

/// `git describe --always --dirty` of the current folder's checkout, if any.
fn git_describe() -> Option<String> {
    let out = std::process::Command::new("git")
        .args(["describe", "--always", "--dirty"])
        .stderr(std::process::Stdio::null())
        .output()
        .ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
        .filter(|s| !s.is_empty())
}

/// A benchmark session on one GPU context.
pub struct Bench<'a> {
    pub ctx: &'a GpuContext,
    pub options: &'a BenchOptions,
    pub progress: ProgressBar,
}

impl Bench<'_> {
    /// Steps of [`run`](Self::run) for `scenes`: one per scene × technique × light count.
    pub fn steps(options: &BenchOptions, scenes: usize) -> u64 {
        (scenes * options.techniques.len() * options.lights.len()) as u64
    }

    /// Measures every scene × technique × light count.
    pub fn run(&self, scenes: &[BenchScene]) -> Result<BenchReport, BenchError> {
        let o = self.options;
        if o.lights.is_empty() || o.techniques.is_empty() {
            return Err(BenchError::Invalid(
                "nothing to measure: no light counts or no techniques".into(),
            ));
        }
        let mut report = BenchReport {
            schema_version: SCHEMA_VERSION,
            context: context(self.ctx),
            settings: o.to_json(),
            rows: Vec::new(),
            accuracy: Vec::new(),
            texture_quality: Vec::new(),
            notes: Vec::new(),
        };
        report.notes.push(if o.keep_scene_lights {
            "scene lights: kept beside the generated grid".to_string()
        } else {
            "scene lights: replaced by the generated grid (ambient kept; 0 lights keeps the scene's own)"
                .to_string()
        });
        if !self.ctx.caps.timestamps() {
            report.notes.push(
                "the adapter has no TIMESTAMP_QUERY: GPU times are 0; compare frame_ms".into(),
            );
        }
        for s in scenes {
            let mut run = SceneRun::open(self.ctx, &s.pack, &o.camera, o.width, o.height)?;
            for &technique in &o.techniques {
                let mut shaders = ShaderLibrary::new();
                let mut renderer =
                    technique.build(self.ctx, &run.gpu, o.width, o.height, &o.settings);
                for fallback in renderer.fallbacks() {
                    report.notes.push(format!("{}: {fallback}", run.name));
                }
                for &n in &o.lights {
                    super::step(
                        &self.progress,
                        format!(
                            "{} · {technique} · {}",
                            run.name,
                            shadelab_format::count(n, "light", "lights")
                        ),
                    );
                    let lights = run.set_lights(n, o);
                    let m = run.measure(self.ctx, renderer.as_mut(), &mut shaders, o, false)?;
                    report
                        .rows
                        .push(run.row(technique, lights, renderer.as_ref(), &m));
                    self.progress.inc(1);
                }
            }
        }
        report.context.load_average_end = load_average();
        Ok(report)
    }
}
