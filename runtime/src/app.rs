//! The window: winit 0.30 (`ApplicationHandler`), one surface, the fly camera and the keys of
//! the original engine.
//!
//! | key | action |
//! |---|---|
//! | W / A / S / D | move along the view / strafe |
//! | mouse, with Shift held | look around (rotation is locked otherwise) |
//! | wheel | movement speed |
//! | F5 / Shift+F5 | next / previous technique |
//! | F7 / Shift+F7 | next / previous view: the scene's cameras, then a camera framing the scene |
//! | E / Q | next / previous scene (when several are open) |
//! | F4 | reload shaders from `shaders/` (kept as they were if a variant compiled so far no longer validates); a saved `.wgsl` file reloads them too |
//! | F9 | save the frame as `shots/SCENE-TECHNIQUE-TIME.png` (in the current folder) |
//! | F1 | wireframe over the picture on / off |
//! | F2 | instance bounding boxes on / off (green drawn, red culled) |
//! | F3 | light volumes on / off |
//! | F6 | vertex properties: normals, tangents, UVs, then off (says which meshes lack one) |
//! | F8 / Shift+F8 | next / previous buffer view of the technique (G-buffer targets, light buffers, ids, edges, lights-per-pixel heat map), then off |
//! | F11 | the light sweep of `player bench` on the scene shown, every technique, into `--sweep-out` (progress in the HUD and the title) |
//! | Alt+Enter | full screen / windowed |
//! | O | orbit the scene's centre (mouse with Shift turns, W / S distance, A / D circle) or fly again |
//! | Space | pause / resume animation |
//! | Tab | show / hide the HUD (times, passes, counters, settings you can change, keys) |
//! | H | print the keys |
//! | Esc | quit |
//!
//! A `.dae`, a pack or a folder dropped on the window opens it (a `.dae` or folder cooked
//! through `--cache` first) and it becomes the current scene; one that fails to open prints its
//! error and the scene shown stays. When standard input is not a terminal, the window also reads
//! commands from it, one a line: `open PATH` does what dropping PATH does (scripts and the window
//! test use it).
//!
//! The title shows the scene, the technique, frame time, GPU pass times and the counters; the
//! HUD ([`crate::hud`]) shows more, and changes the precision settings and a generated light
//! grid live. F9 saves what the window shows, the HUD included when it is shown (a copy of the
//! surface texture; where the surface cannot be copied, the frame is rendered again offscreen,
//! without the HUD).

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Instant, SystemTime};

use winit::application::ApplicationHandler;
use winit::event::{DeviceEvent, DeviceId, ElementState, MouseScrollDelta, WindowEvent};
use winit::event_loop::{ActiveEventLoop, ControlFlow, EventLoop, EventLoopProxy};
use winit::keyboard::{KeyCode, ModifiersState, PhysicalKey};
use winit::window::{Window, WindowId};

use crate::camera::{FlyCamera, FlyInput};
use crate::cli::CameraChoice;
use crate::gpu::{self, GpuContext, GpuOptions};
use crate::headless::{Offscreen, OUTPUT_FORMAT};
use crate::hud::{Hud, HudControls, HudFrame, SweepProgress};
use crate::pack::PackFile;
use crate::renderer::{
    FrameData, FrameInputs, GBufferSettings, GpuScene, PassTiming, RenderError, Renderer, Technique,
};
use crate::scene::Scene;
use crate::shaders::ShaderLibrary;
use crate::sweep::{Sweep, SweepOptions};

/// The keys of the window, for `player --help` (the same as the module doc's table).
pub const WINDOW_KEYS: &str = "\
Window keys:
  W / A / S / D           move forward / left / back / right along the view
  mouse, with Shift held  look around (rotation is locked otherwise)
  mouse wheel             movement speed
  F5 / Shift+F5           next / previous technique
  F7 / Shift+F7           next / previous view: the scene's cameras, then one framing the scene
  F4                      reload shaders from shaders/ (saving a .wgsl file there also does)
  F9                      save the frame as shots/SCENE-TECHNIQUE-TIME.png
  F1                      wireframe over the picture on / off
  F2                      instance bounding boxes on / off (green drawn, red culled)
  F3                      light volumes on / off
  F6                      vertex properties: normals, tangents, UVs, then off
  F8 / Shift+F8           next / previous buffer view (G-buffer, light buffers, ids, edges, heat map)
  F11                     light sweep of every technique on this scene (--sweep-*), as player bench
  Alt+Enter               full screen / windowed
  O                       orbit the scene's centre / fly again
  Space                   pause / resume animation
  E / Q                   next / previous scene (when several are open)
  Tab                     show / hide the HUD
  H                       print these keys
  Esc                     quit
A .dae, pack or folder dropped on the window opens it (cooked through --cache).";

/// True when a display server is reachable through the environment.
pub fn has_display() -> bool {
    let set = |v: &str| std::env::var_os(v).is_some_and(|s| !s.is_empty());
    set("DISPLAY") || set("WAYLAND_DISPLAY") || cfg!(any(windows, target_os = "macos"))
}

/// The message for a machine without a display.
pub const NO_DISPLAY: &str = "no display: neither $DISPLAY nor $WAYLAND_DISPLAY is set, so the player cannot open a window.\n\
Render headless instead, for example:\n    player render PACK --renderer forward --size 1280x720 --out frame.png\n\
(cook a scene first with `cooker build assets/ --out cache/`; `player render` prints the adapter, counters and GPU pass timings).";

/// Why the window could not run.
#[derive(Debug, thiserror::Error)]
pub enum AppError {
    #[error("{0}")]
    NoDisplay(&'static str),
    #[error("window system: {0}")]
    EventLoop(#[from] winit::error::EventLoopError),
    #[error("{0}")]
    Startup(String),
}

/// What the window starts with.
#[derive(Debug, Clone)]
pub struct WindowOptions {
    pub technique: Technique,
    /// The first scene's first view (`--camera`); later scenes start from their default.
    pub camera: CameraChoice,
    /// The deferred techniques' settings (the fallbacks a renderer makes are printed as
    /// warnings).
    pub settings: GBufferSettings,
    /// The backend and adapter.
    pub gpu: GpuOptions,
    /// List every optional GPU feature (otherwise only the missing ones).
    pub verbose: bool,
    /// docs/SHADING.md's headlight for scenes without point, spot or directional light
    /// (`--no-headlight` sets `false`).
    pub headlight: bool,
    /// Where a dropped `.dae` or folder is cooked (`--cache`).
    pub cache: PathBuf,
    /// What F11 measures and where it writes.
    pub sweep: SweepOptions,
}

impl Default for WindowOptions {
    /// Forward shading from the default camera, default settings, backend and adapter.
    fn default() -> Self {
        WindowOptions {
            technique: Technique::Forward,
            camera: CameraChoice::Default,
            settings: GBufferSettings::default(),
            gpu: GpuOptions::default(),
            verbose: false,
            headlight: true,
            cache: PathBuf::from("cache"),
            sweep: SweepOptions::default(),
        }
    }
}

/// Opens a window on the packs and runs until it is closed.
pub fn run(packs: Vec<PathBuf>, options: WindowOptions) -> Result<(), AppError> {
    if !has_display() {
        return Err(AppError::NoDisplay(NO_DISPLAY));
    }
    if packs.is_empty() {
        return Err(AppError::Startup("no packs to open".into()));
    }
    let event_loop = EventLoop::<UserEvent>::with_user_event().build()?;
    event_loop.set_control_flow(ControlFlow::Poll);
    if !std::io::stdin().is_terminal() {
        read_commands(event_loop.create_proxy());
    }
    let mut app = App {
        packs,
        options,
        state: None,
        error: None,
    };
    event_loop.run_app(&mut app)?;
    match app.error {
        Some(e) => Err(AppError::Startup(e)),
        None => Ok(()),
    }
}

/// What reaches the event loop from outside the window system.
#[derive(Debug)]
enum UserEvent {
    /// Open a path as if it were dropped on the window (`open PATH` on standard input).
    Open(PathBuf),
}

/// Reads `open PATH` lines from standard input on a thread of its own, until it closes.
fn read_commands(proxy: EventLoopProxy<UserEvent>) {
    std::thread::spawn(move || {
        for line in std::io::stdin().lines() {
            let Ok(line) = line else { break };
            let line = line.trim();
            if line.is_empty() {
                continue;
            }
            match line.split_once(' ') {
                Some(("open", path)) if !path.trim().is_empty() => {
                    if proxy
                        .send_event(UserEvent::Open(PathBuf::from(path.trim())))
                        .is_err()
                    {
                        break;
                    }
                }
                _ => eprintln!("unknown command {line:?} on standard input (known: open PATH)"),
            }
        }
    });
}

/// An open pack: the map, the scene read from it and its GPU uploads.
struct Loaded {
    gpu: GpuScene,
    scene: Scene,
    file: PackFile,
}

struct State {
    window: Arc<Window>,
    surface: wgpu::Surface<'static>,
    config: wgpu::SurfaceConfiguration,
    ctx: GpuContext,
    shaders: ShaderLibrary,
    loaded: Loaded,
    scene_index: usize,
    renderer: Box<dyn Renderer>,
    settings: GBufferSettings,
    headlight: bool,
    fly: FlyCamera,
    input: FlyInput,
    modifiers: ModifiersState,
    camera_index: Option<usize>,
    /// Animation time, seconds; it stands still while `paused`.
    anim_time: f64,
    paused: bool,
    hud: Hud,
    /// Lights of a generated grid added to the scene's own (the HUD's control).
    generated_lights: u32,
    /// The scene's own lights, before any generated ones.
    own_lights: Vec<crate::scene::SceneLight>,
    /// The last error worth showing in the HUD.
    message: Option<String>,
    /// The last outcome worth showing in the HUD that is not an error (a finished sweep).
    notice: Option<String>,
    /// The counters of the last frame drawn.
    counters: crate::cull::Counters,
    /// F9 was pressed: save the next presented frame.
    shot_requested: bool,
    /// The surface can be copied from (F9 saves exactly what is shown).
    surface_copy: bool,
    last: Instant,
    frame_ms: f64,
    passes: Vec<PassTiming>,
    last_title: Instant,
    /// When the HUD last read the light grid's counters back (it waits for them twice a
    /// second).
    last_counters: Instant,
    /// Watches the shader folder: a saved `.wgsl` file reloads the shaders as F4 does.
    shader_watch: Option<ShaderWatch>,
    /// F11's sweep while it runs.
    sweep: Option<Sweep>,
    sweep_options: SweepOptions,
    gpu_options: GpuOptions,
    /// When the last frame was shown during a sweep (a few a second).
    last_sweep_frame: Instant,
}

/// The shader folder's watcher and the events it sends.
struct ShaderWatch {
    _watcher: notify::RecommendedWatcher,
    events: std::sync::mpsc::Receiver<notify::Result<notify::Event>>,
    /// A change was seen: reload once the files have been quiet until then (an editor's save
    /// is several events).
    reload_at: Option<Instant>,
}

impl ShaderWatch {
    /// How long the folder must be quiet after a change before the shaders are reloaded.
    const QUIET: std::time::Duration = std::time::Duration::from_millis(150);

    fn new(dir: &Path) -> Result<ShaderWatch, String> {
        use notify::Watcher as _;
        let (tx, events) = std::sync::mpsc::channel();
        let mut watcher = notify::recommended_watcher(tx).map_err(|e| e.to_string())?;
        watcher
            .watch(dir, notify::RecursiveMode::Recursive)
            .map_err(|e| format!("{}: {e}", dir.display()))?;
        Ok(ShaderWatch {
            _watcher: watcher,
            events,
            reload_at: None,
        })
    }

    /// True once a change to a `.wgsl` file has been followed by [`Self::QUIET`] of quiet.
    fn due(&mut self, now: Instant) -> bool {
        while let Ok(event) = self.events.try_recv() {
            let Ok(event) = event else { continue };
            let changes = matches!(
                event.kind,
                notify::EventKind::Create(_)
                    | notify::EventKind::Modify(_)
                    | notify::EventKind::Remove(_)
            );
            if changes
                && event
                    .paths
                    .iter()
                    .any(|p| p.extension().is_some_and(|e| e == "wgsl"))
            {
                self.reload_at = Some(now + Self::QUIET);
            }
        }
        match self.reload_at {
            Some(at) if now >= at => {
                self.reload_at = None;
                true
            }
            _ => false,
        }
    }
}

struct App {
    packs: Vec<PathBuf>,
    options: WindowOptions,
    state: Option<State>,
    error: Option<String>,
}

fn load(ctx: &GpuContext, path: &Path, headlight: bool) -> Result<Loaded, String> {
    let file = PackFile::open(path).map_err(|e| e.to_string())?;
    let mut scene = Scene::from_pack(file.pack());
    scene.headlight = headlight;
    if scene.has_headlight() {
        eprintln!("{}: {}", path.display(), crate::headless::HEADLIGHT_NOTE);
    }
    let gpu = GpuScene::from_file(ctx, &file, &scene);
    eprintln!("{}", open_line(path, &file.timings));
    Ok(Loaded { gpu, scene, file })
}

/// The console's load line: the time to open a pack and its steps, the content hash among them
/// as in `player render`'s report (`opened PACK in 3.1 ms (map 0.1 ms, hash 2.5 ms, validate
/// 0.5 ms)`, or `hash skipped: --no-verify-hash`).
fn open_line(path: &Path, t: &crate::pack::OpenTimings) -> String {
    let ms = |d: std::time::Duration| d.as_secs_f64() * 1e3;
    let hash = match t.hash {
        Some(h) => format!("hash {:.1} ms", ms(h)),
        None => "hash skipped: --no-verify-hash".to_string(),
    };
    format!(
        "opened {} in {:.1} ms (map {:.1} ms, {hash}, validate {:.1} ms)",
        path.display(),
        ms(t.map + t.hash.unwrap_or_default() + t.validate),
        ms(t.map),
        ms(t.validate)
    )
}

/// Builds `technique` for the surface, printing the fallbacks its settings needed.
fn build(
    ctx: &GpuContext,
    scene: &GpuScene,
    technique: Technique,
    config: &wgpu::SurfaceConfiguration,
    settings: &GBufferSettings,
) -> Box<dyn Renderer> {
    let renderer = technique.build(ctx, scene, config.width, config.height, settings);
    for w in renderer.fallbacks() {
        eprintln!("warning: {w}");
    }
    renderer
}

/// The fly camera at scene camera `camera`, or at the framing view for `None`.
fn fly_for(scene: &Scene, aspect: f32, camera: Option<usize>) -> FlyCamera {
    let view = match camera {
        Some(i) => scene.view_or_default(i, aspect),
        None => scene.framing_view(aspect),
    };
    FlyCamera::from_view(&view, fly_speed(scene))
}

/// The fly camera's first speed: a tenth of the scene's diagonal per second, at least 0.5.
fn fly_speed(scene: &Scene) -> f64 {
    (scene.instance_bounds().diagonal() / 10.0).max(0.5)
}

impl State {
    fn new(
        event_loop: &ActiveEventLoop,
        packs: &[PathBuf],
        options: &WindowOptions,
    ) -> Result<State, String> {
        let (technique, settings, choice) = (options.technique, options.settings, &options.gpu);
        let headlight = options.headlight;
        let window = Arc::new(
            event_loop
                .create_window(
                    Window::default_attributes()
                        .with_title("shadelab player")
                        .with_inner_size(winit::dpi::LogicalSize::new(1280.0, 720.0)),
                )
                .map_err(|e| format!("cannot create a window: {e}"))?,
        );
        let mut last_err = String::from("no backend");
        let mut made = None;
        let mut errors = Vec::new();
        for backends in choice.candidates() {
            let instance = gpu::new_instance(backends);
            let surface = match instance.create_surface(window.clone()) {
                Ok(s) => s,
                Err(e) => {
                    last_err = e.to_string();
                    continue;
                }
            };
            match GpuContext::with_instance_for(
                instance,
                backends,
                Some(&surface),
                choice.adapter.as_deref(),
            ) {
                Ok(ctx) => {
                    made = Some((ctx, surface));
                    break;
                }
                Err(e) => errors.push(e),
            }
        }
        if made.is_none() && !errors.is_empty() {
            last_err = gpu::merge_errors(errors).to_string();
        }
        let (ctx, surface) = made.ok_or(last_err)?;
        println!("adapter: {}", ctx.describe());
        if options.verbose {
            print!("{}", ctx.caps.report());
        } else {
            for (name, _, without) in ctx.caps.optional().into_iter().filter(|f| !f.1) {
                println!("  feature {name} missing: {without}");
            }
        }
        let size = window.inner_size();
        let mut config = surface
            .get_default_config(&ctx.adapter, size.width.max(1), size.height.max(1))
            .ok_or("the adapter cannot present to this window")?;
        // F9 copies what is shown, where the surface allows it and its texels are 8-bit RGBA
        // or BGRA.
        let surface_copy = surface
            .get_capabilities(&ctx.adapter)
            .usages
            .contains(wgpu::TextureUsages::COPY_SRC)
            && shot_swizzle(config.format).is_some();
        if surface_copy {
            config.usage |= wgpu::TextureUsages::COPY_SRC;
        }
        surface.configure(&ctx.device, &config);
        let path = packs.first().ok_or("no packs")?;
        let loaded = load(&ctx, path, headlight)?;
        let shaders = ShaderLibrary::new();
        let mut shader_watch = None;
        if let Some(d) = shaders.dir() {
            match ShaderWatch::new(d) {
                Ok(w) => {
                    shader_watch = Some(w);
                    println!(
                        "shaders: {} (F4 reloads; so does saving a file there)",
                        d.display()
                    );
                }
                Err(e) => println!(
                    "shaders: {} (F4 reloads; changes are not watched: {e})",
                    d.display()
                ),
            }
        }
        let renderer = build(&ctx, &loaded.gpu, technique, &config, &settings);
        let aspect = config.width as f32 / config.height.max(1) as f32;
        let view = options
            .camera
            .view(path, &loaded.scene, aspect)
            .map_err(|e| e.to_string())?;
        let camera_index = options
            .camera
            .index(path, &loaded.scene)
            .map_err(|e| e.to_string())?;
        match camera_index {
            Some(i) => println!("camera: {i} {:?}", loaded.scene.cameras[i].name),
            None => println!("camera: framing the scene"),
        }
        let fly = FlyCamera::from_view(&view, fly_speed(&loaded.scene));
        let now = Instant::now();
        let hud = Hud::new(&window, &ctx, config.format);
        let own_lights = loaded.scene.lights.clone();
        Ok(State {
            window,
            surface,
            config,
            ctx,
            shaders,
            loaded,
            scene_index: 0,
            renderer,
            settings,
            headlight,
            fly,
            input: FlyInput::default(),
            modifiers: ModifiersState::empty(),
            camera_index,
            anim_time: 0.0,
            paused: false,
            hud,
            generated_lights: 0,
            own_lights,
            message: None,
            notice: None,
            counters: Default::default(),
            shot_requested: false,
            surface_copy,
            last: now,
            frame_ms: 0.0,
            passes: Vec::new(),
            last_title: now,
            last_counters: now,
            shader_watch,
            sweep: None,
            sweep_options: options.sweep.clone(),
            gpu_options: options.gpu.clone(),
            last_sweep_frame: now,
        })
    }

    fn aspect(&self) -> f32 {
        self.config.width as f32 / self.config.height.max(1) as f32
    }

    fn resize(&mut self, width: u32, height: u32) {
        if width == 0 || height == 0 {
            return;
        }
        self.config.width = width;
        self.config.height = height;
        self.surface.configure(&self.ctx.device, &self.config);
        self.renderer.resize(&self.ctx, width, height);
    }

    fn switch_technique(&mut self, step: i32) {
        let next = self.renderer.technique().cycle(step);
        self.renderer = build(
            &self.ctx,
            &self.loaded.gpu,
            next,
            &self.config,
            &self.settings,
        );
        println!("technique: {next}");
    }

    fn switch_scene(&mut self, packs: &[PathBuf], step: i32) {
        if packs.len() < 2 {
            return;
        }
        let i = (self.scene_index as i32 + step).rem_euclid(packs.len() as i32) as usize;
        if let Err(e) = self.show_scene(&packs[i], i) {
            eprintln!("{e}");
            self.message = Some(e);
        }
    }

    /// Opens `path` as the current scene (number `index` of the list), from its default view;
    /// on failure the scene shown stays.
    fn show_scene(&mut self, path: &Path, index: usize) -> Result<(), String> {
        let l = load(&self.ctx, path, self.headlight)?;
        let t = self.renderer.technique();
        self.renderer = build(&self.ctx, &l.gpu, t, &self.config, &self.settings);
        self.loaded = l;
        self.scene_index = index;
        self.anim_time = 0.0;
        self.own_lights = self.loaded.scene.lights.clone();
        if self.generated_lights > 0 {
            self.set_generated_lights(self.generated_lights);
        }
        // The default view: camera 0 (so F7 goes on to camera 1), or the framing one.
        self.camera_index = (!self.loaded.scene.cameras.is_empty()).then_some(0);
        self.fly = fly_for(&self.loaded.scene, self.aspect(), self.camera_index);
        println!("scene: {}", self.loaded.scene.name);
        Ok(())
    }

    /// A dropped (or `open`ed) path: cooked through the cache unless it is a pack, added to
    /// the scene list and shown. Whatever fails is printed, and the scene shown stays.
    fn open_path(&mut self, path: &Path, cache: &Path, packs: &mut Vec<PathBuf>) {
        println!("opening {}", path.display());
        let found = match crate::cook::packs_for(Some(path), cache) {
            Ok(found) if found.is_empty() => {
                self.fail(format!("cannot open {}: no scene in it", path.display()));
                return;
            }
            Ok(found) => found,
            Err(e) => {
                self.fail(format!("cannot open {}: {e}", path.display()));
                return;
            }
        };
        let first = &found[0];
        // Already in the list: show that entry instead of adding it again.
        let index = packs.iter().position(|p| p == first).unwrap_or(packs.len());
        if let Err(e) = self.show_scene(first, index) {
            self.fail(format!("cannot open {}: {e}", path.display()));
            return;
        }
        self.message = None;
        for p in found {
            if !packs.contains(&p) {
                packs.push(p);
            }
        }
    }

    /// F7 (`step` 1) and Shift+F7 (−1): the scene's cameras in document order, then the
    /// framing view, then around again. The first press leaves the view shown.
    fn cycle_camera(&mut self, step: i32) {
        let n = self.loaded.scene.cameras.len();
        self.camera_index = cycle_view(self.camera_index, n, step);
        let speed = self.fly.speed;
        self.fly = fly_for(&self.loaded.scene, self.aspect(), self.camera_index);
        self.fly.speed = speed;
        match self.camera_index {
            Some(i) => println!("camera {i}: {}", self.loaded.scene.cameras[i].name),
            None if n == 0 => println!(
                "camera: framing the scene ({} has no cameras)",
                self.loaded.file.path().display()
            ),
            None => println!("camera: framing the scene"),
        }
    }

    fn toggle_orbit(&mut self) {
        if self.fly.orbit.is_some() {
            self.fly.stop_orbit();
            println!("camera: flying");
        } else {
            let bounds = self.loaded.scene.instance_bounds();
            let center = if bounds.center().is_finite() {
                bounds.center()
            } else {
                self.fly.position + self.fly.forward()
            };
            self.fly
                .start_orbit(center, (bounds.diagonal() / 2.0).max(1.0));
            println!("camera: orbiting the scene's centre (O flies again)");
        }
    }

    /// Prints `message` and keeps it for the HUD.
    fn fail(&mut self, message: String) {
        eprintln!("{message}");
        self.message = Some(message);
    }

    /// Replaces the generated light grid: `n` lights over the scene's bounds (the bench's
    /// grid, radius half a spacing) beside the scene's own lights; 0 removes it.
    fn set_generated_lights(&mut self, n: u32) {
        use crate::bench::lights::{GridOptions, LightGrid};
        self.generated_lights = n;
        let mut lights = self.own_lights.clone();
        if n > 0 {
            let grid = LightGrid::new(
                &self.loaded.scene.instance_bounds(),
                n,
                GridOptions::default(),
            );
            lights.extend(grid.lights);
        }
        self.loaded.scene.lights = lights;
        self.loaded.scene.place_lights();
        self.loaded.gpu.refresh_light_kinds(&self.loaded.scene);
        println!("generated lights: {n}");
    }

    /// The HUD changed a setting: rebuild the renderer with it.
    fn set_settings(&mut self, settings: GBufferSettings) {
        self.settings = settings;
        let t = self.renderer.technique();
        self.renderer = build(&self.ctx, &self.loaded.gpu, t, &self.config, &self.settings);
        println!("settings: {}", self.settings.line());
    }

    /// Alt+Enter: borderless full screen on the window's monitor, or back to the window.
    fn toggle_fullscreen(&mut self) {
        if self.window.fullscreen().is_some() {
            self.window.set_fullscreen(None);
            println!("windowed");
        } else {
            self.window
                .set_fullscreen(Some(winit::window::Fullscreen::Borderless(None)));
            println!("full screen");
        }
    }

    /// F9: the next presented frame is saved.
    fn screenshot(&mut self) {
        self.shot_requested = true;
    }

    /// Writes `image` to `shots/SCENE-TECHNIQUE-TIME.png` (through a temporary file, so a
    /// reader never sees a part of it) and says where.
    fn write_shot(&mut self, image: crate::image::Image) {
        match self.write_shot_file(&image) {
            Ok(path) => println!("saved {}", path.display()),
            Err(e) => self.fail(format!("screenshot failed: {e}")),
        }
    }

    /// F9 without a copyable surface: the current view rendered again offscreen.
    fn render_offscreen(&mut self) -> Result<crate::image::Image, String> {
        let offscreen = Offscreen::new(&self.ctx, self.config.width, self.config.height);
        self.draw(&offscreen.view, OUTPUT_FORMAT, false)
            .1
            .map_err(|e| e.to_string())?;
        offscreen.read(&self.ctx).map_err(|e| e.to_string())
    }

    /// Prepares the current view at the window's size and animation time and renders it into
    /// `output` (of `format`): the frame's data, and the renderer's pass timings.
    fn draw(
        &mut self,
        output: &wgpu::TextureView,
        format: wgpu::TextureFormat,
        wait_for_timings: bool,
    ) -> (FrameData, Result<Vec<PassTiming>, RenderError>) {
        let frame = self.loaded.gpu.prepare(
            &self.ctx,
            &self.loaded.scene,
            &self.fly.view(),
            self.config.width,
            self.config.height,
            self.anim_time as f32,
        );
        let result = self.renderer.render(
            &self.ctx,
            &mut self.shaders,
            &FrameInputs {
                scene: &self.loaded.gpu,
                frame: &frame,
                output,
                output_format: format,
                wait_for_timings,
            },
        );
        (frame, result)
    }

    fn write_shot_file(&self, image: &crate::image::Image) -> Result<PathBuf, String> {
        let dir = PathBuf::from("shots");
        std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        // The scene's source name without its `.dae`.
        let scene = Path::new(&self.loaded.scene.name).file_stem().map_or_else(
            || self.loaded.scene.name.clone(),
            |s| s.to_string_lossy().into_owned(),
        );
        let name = shot_name(&scene, self.renderer.technique().name(), SystemTime::now());
        let path = dir.join(&name);
        let tmp = dir.join(format!(".{name}.tmp"));
        image
            .save_png_as(&tmp)
            .map_err(|e| format!("{}: {e}", tmp.display()))?;
        std::fs::rename(&tmp, &path).map_err(|e| format!("{}: {e}", path.display()))?;
        Ok(path)
    }

    fn reload_shaders(&mut self) {
        // Re-validate every variant compiled so far, from disk, before dropping the working
        // modules.
        match self.shaders.check_compiled() {
            Ok(()) => {
                let g = self.shaders.reload();
                println!("shaders reloaded (generation {g})");
                if self
                    .message
                    .as_deref()
                    .is_some_and(|m| m.starts_with("shaders not reloaded"))
                {
                    self.message = None;
                }
            }
            Err(e) => self.fail(format!(
                "shaders not reloaded, the new ones do not validate:\n{e}"
            )),
        }
    }

    /// Draws the HUD over `view` (the surface texture) when it is shown, or the sweep's
    /// progress while one runs, and applies what its controls changed.
    fn paint_hud(&mut self, view: &wgpu::TextureView, cpu_ms: f64) {
        let camera = match self.camera_index {
            _ if self.fly.orbit.is_some() => "orbiting the centre".to_string(),
            Some(i) => format!("{i} {:?}", self.loaded.scene.cameras[i].name),
            None => "framing the scene".to_string(),
        };
        let before = HudControls {
            settings: self.settings,
            generated_lights: self.generated_lights,
        };
        let sweep = self.sweep.as_ref().map(|s| {
            let (done, all, step) = s.progress();
            SweepProgress {
                done,
                all,
                step,
                seconds: s.started.elapsed().as_secs_f64(),
                out: s.out.clone(),
            }
        });
        let after = self.hud.paint(
            &self.window,
            &self.ctx,
            view,
            [self.config.width, self.config.height],
            &HudFrame {
                scene: &self.loaded.scene.name,
                technique: self.renderer.technique(),
                cpu_ms,
                passes: &self.passes,
                counters: &self.counters,
                grid: self.renderer.grid_counters(),
                target_bytes: self.renderer.target_bytes(),
                camera: &camera,
                speed: self.fly.speed,
                features: self.loaded.scene.features,
                paused: self.paused,
                headlight: self.loaded.scene.has_headlight(),
                message: self.message.as_deref(),
                notice: self.notice.as_deref(),
                debug_view: self.renderer.debug_line(),
                sweep: sweep.as_ref(),
                keys: WINDOW_KEYS,
            },
            before,
        );
        if after.settings != before.settings {
            self.set_settings(after.settings);
        }
        if after.generated_lights != before.generated_lights {
            self.set_generated_lights(after.generated_lights);
        }
    }

    /// F11: starts the light sweep on the scene shown (one at a time).
    fn start_sweep(&mut self) {
        if let Some(s) = &self.sweep {
            let (done, all, _) = s.progress();
            println!("a light sweep is already running ({done}/{all} steps)");
            return;
        }
        let camera = match self.camera_index {
            Some(i) => CameraChoice::Index(i),
            None => CameraChoice::Frame,
        };
        let o = &self.sweep_options;
        println!(
            "light sweep: every technique at {} generated lights, {} measured frames at {}x{}, into {} \
             (the window shows only its progress until it ends)",
            o.lights
                .iter()
                .map(u32::to_string)
                .collect::<Vec<_>>()
                .join(", "),
            o.frames,
            o.width,
            o.height,
            o.out.display()
        );
        self.notice = None;
        self.sweep = Some(Sweep::start(
            self.loaded.file.path(),
            o,
            &self.gpu_options,
            self.settings,
            camera,
        ));
    }

    /// A frame while the sweep runs: its progress over a plain background, a few times a
    /// second (the scene is not drawn: it would share the rasteriser with the sweep).
    fn sweep_frame(&mut self) {
        let now = Instant::now();
        self.last_sweep_frame = now;
        // The animation clock does not run on during the sweep.
        self.last = now;
        let Some(sweep) = self.sweep.as_mut() else {
            return;
        };
        if let Some(line) = sweep.new_step_line() {
            println!("{line}");
        }
        let title_line = {
            let (done, all, step) = sweep.progress();
            format!("light sweep {done}/{all}: {step}")
        };
        if let Some(done) = sweep.finished() {
            self.sweep = None;
            match done.result {
                Ok(o) => {
                    let line = format!(
                        "light sweep done in {:.1} s: {}, wrote {} into {}",
                        done.seconds,
                        shadelab_format::count(o.rows as u64, "row", "rows"),
                        shadelab_format::count(o.files.len() as u64, "file", "files"),
                        self.sweep_options.out.display()
                    );
                    println!("{line}");
                    self.notice = Some(line);
                }
                Err(e) => self.fail(format!("light sweep failed: {e}")),
            }
            return;
        }
        let surface_texture = match self.surface.get_current_texture() {
            wgpu::CurrentSurfaceTexture::Success(t)
            | wgpu::CurrentSurfaceTexture::Suboptimal(t) => t,
            wgpu::CurrentSurfaceTexture::Outdated | wgpu::CurrentSurfaceTexture::Lost => {
                self.surface.configure(&self.ctx.device, &self.config);
                return;
            }
            _ => return,
        };
        let view = surface_texture
            .texture
            .create_view(&wgpu::TextureViewDescriptor::default());
        let mut encoder = self
            .ctx
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("sweep background"),
            });
        encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("sweep background"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: &view,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(wgpu::Color {
                        r: 0.02,
                        g: 0.02,
                        b: 0.03,
                        a: 1.0,
                    }),
                    store: wgpu::StoreOp::Store,
                },
            })],
            depth_stencil_attachment: None,
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        self.ctx.queue.submit([encoder.finish()]);
        self.paint_hud(&view, 0.0);
        self.window.pre_present_notify();
        self.ctx.queue.present(surface_texture);
        self.window
            .set_title(&format!("{} — {title_line}", self.loaded.scene.name));
    }

    fn frame(&mut self) {
        if let Some(w) = self.shader_watch.as_mut() {
            if w.due(Instant::now()) {
                println!("shaders changed on disk: reloading");
                self.reload_shaders();
            }
        }
        if self.sweep.is_some() {
            self.sweep_frame();
            return;
        }
        let now = Instant::now();
        let dt = (now - self.last).as_secs_f64();
        self.last = now;
        self.fly.update(&self.input, dt);
        self.input.mouse_dx = 0.0;
        self.input.mouse_dy = 0.0;
        self.input.wheel = 0.0;
        if !self.paused && dt.is_finite() && dt > 0.0 {
            self.anim_time += dt;
        }
        if self.loaded.scene.is_animated() {
            self.loaded.scene.update(self.anim_time);
        }
        let surface_texture = match self.surface.get_current_texture() {
            wgpu::CurrentSurfaceTexture::Success(t)
            | wgpu::CurrentSurfaceTexture::Suboptimal(t) => t,
            wgpu::CurrentSurfaceTexture::Outdated | wgpu::CurrentSurfaceTexture::Lost => {
                self.surface.configure(&self.ctx.device, &self.config);
                return;
            }
            _ => return,
        };
        let view = surface_texture
            .texture
            .create_view(&wgpu::TextureViewDescriptor::default());
        let (w, h) = (self.config.width, self.config.height);
        // The HUD's light-grid counters are read back from the GPU: wait for them twice a
        // second while it is shown (the other frames do not wait).
        let wait = self.hud.visible && (now - self.last_counters).as_secs_f64() >= 0.5;
        if wait {
            self.last_counters = now;
        }
        let (frame, result) = self.draw(&view, self.config.format, wait);
        match result {
            Ok(p) => {
                if !p.is_empty() {
                    self.passes = p;
                }
            }
            Err(e) => self.fail(format!("frame failed: {e}")),
        }
        self.hud.record(dt * 1e3, &self.passes);
        self.counters = frame.counters;
        self.paint_hud(&view, dt * 1e3);
        if std::mem::take(&mut self.shot_requested) {
            let image = if self.surface_copy {
                crate::headless::read_texture(&self.ctx, &surface_texture.texture)
                    .map_err(|e| e.to_string())
                    .map(|mut rgba| {
                        if shot_swizzle(self.config.format) == Some(true) {
                            for px in rgba.chunks_exact_mut(4) {
                                px.swap(0, 2);
                            }
                        }
                        crate::image::Image {
                            width: w,
                            height: h,
                            rgba,
                        }
                    })
            } else {
                self.render_offscreen()
            };
            match image {
                Ok(image) => self.write_shot(image),
                Err(e) => self.fail(format!("screenshot failed: {e}")),
            }
        }
        self.window.pre_present_notify();
        self.ctx.queue.present(surface_texture);
        self.frame_ms = 0.9 * self.frame_ms + 0.1 * dt * 1e3;
        if (now - self.last_title).as_secs_f64() > 0.5 {
            self.last_title = now;
            let gpu: Vec<String> = self
                .passes
                .iter()
                .map(|p| format!("{} {:.2}", p.name, p.gpu_ms))
                .collect();
            self.window.set_title(&format!(
                "{} — {} — {:.1} ms/frame — GPU ms: {} — {}",
                self.loaded.scene.name,
                self.renderer.name(),
                self.frame_ms,
                gpu.join(", "),
                frame.counters.line()
            ));
        }
    }
}

/// How often the window shows a sweep's progress while it runs.
const SWEEP_FRAME_INTERVAL: std::time::Duration = std::time::Duration::from_millis(250);

/// For a surface format F9 can copy: `Some(true)` when its bytes are BGRA (swapped into RGBA for
/// the PNG), `Some(false)` when RGBA, `None` otherwise.
fn shot_swizzle(format: wgpu::TextureFormat) -> Option<bool> {
    use wgpu::TextureFormat as F;
    match format {
        F::Bgra8Unorm | F::Bgra8UnormSrgb => Some(true),
        F::Rgba8Unorm | F::Rgba8UnormSrgb => Some(false),
        _ => None,
    }
}

/// The view after `current` (`None`: the framing view) among `cameras` scene cameras and the
/// framing view, `step` 1 forward or −1 back, wrapping around.
fn cycle_view(current: Option<usize>, cameras: usize, step: i32) -> Option<usize> {
    // Views 0..cameras are the scene's cameras; view `cameras` is the framing one.
    let views = cameras as i64 + 1;
    let at = current.map_or(cameras as i64, |i| i.min(cameras) as i64);
    let next = (at + step.signum() as i64).rem_euclid(views) as usize;
    (next < cameras).then_some(next)
}

/// `SCENE-TECHNIQUE-YYYYMMDD-HHMMSS.mmm.png` (UTC), with the scene's name made safe for a file
/// name.
fn shot_name(scene: &str, technique: &str, at: SystemTime) -> String {
    let safe: String = scene
        .chars()
        .map(|c| {
            if c.is_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    let since = at
        .duration_since(SystemTime::UNIX_EPOCH)
        .unwrap_or_default();
    let secs = since.as_secs();
    let (y, m, d) = civil_from_days((secs / 86_400) as i64);
    let s = secs % 86_400;
    format!(
        "{safe}-{technique}-{y:04}{m:02}{d:02}-{:02}{:02}{:02}.{:03}.png",
        s / 3600,
        s / 60 % 60,
        s % 60,
        since.subsec_millis()
    )
}

/// Days since 1970-01-01 to a proleptic Gregorian (year, month, day) (H. Hinnant's algorithm).
fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    let y = yoe + era * 400 + i64::from(m <= 2);
    (y, m, d)
}

impl ApplicationHandler<UserEvent> for App {
    fn resumed(&mut self, event_loop: &ActiveEventLoop) {
        if self.state.is_some() {
            return;
        }
        match State::new(event_loop, &self.packs, &self.options) {
            Ok(s) => self.state = Some(s),
            Err(e) => {
                self.error = Some(e);
                event_loop.exit();
            }
        }
    }

    fn user_event(&mut self, _event_loop: &ActiveEventLoop, event: UserEvent) {
        let Some(state) = self.state.as_mut() else {
            return;
        };
        match event {
            UserEvent::Open(path) => state.open_path(&path, &self.options.cache, &mut self.packs),
        }
    }

    fn window_event(&mut self, event_loop: &ActiveEventLoop, _id: WindowId, event: WindowEvent) {
        let Some(state) = self.state.as_mut() else {
            return;
        };
        // Tab is the HUD's own key; egui would take it to move its focus.
        if let WindowEvent::KeyboardInput { event: k, .. } = &event {
            if k.physical_key == PhysicalKey::Code(KeyCode::Tab) {
                if k.state == ElementState::Pressed && !k.repeat {
                    state.hud.visible = !state.hud.visible;
                    println!("HUD {}", if state.hud.visible { "shown" } else { "hidden" });
                }
                return;
            }
        }
        if state.hud.on_event(&state.window, &event) {
            return;
        }
        match event {
            WindowEvent::CloseRequested => event_loop.exit(),
            WindowEvent::Resized(size) => state.resize(size.width, size.height),
            WindowEvent::DroppedFile(path) => {
                state.open_path(&path, &self.options.cache, &mut self.packs)
            }
            WindowEvent::ModifiersChanged(m) => {
                state.modifiers = m.state();
                state.input.rotate = state.modifiers.shift_key();
            }
            WindowEvent::MouseWheel { delta, .. } => {
                state.input.wheel += match delta {
                    MouseScrollDelta::LineDelta(_, y) => y,
                    MouseScrollDelta::PixelDelta(p) => (p.y / 40.0) as f32,
                };
            }
            WindowEvent::KeyboardInput { event, .. } => {
                let pressed = event.state == ElementState::Pressed;
                let PhysicalKey::Code(code) = event.physical_key else {
                    return;
                };
                match code {
                    KeyCode::KeyW => state.input.forward = pressed,
                    KeyCode::KeyS => state.input.back = pressed,
                    KeyCode::KeyA => state.input.left = pressed,
                    KeyCode::KeyD => state.input.right = pressed,
                    _ if !pressed || event.repeat => {}
                    KeyCode::Escape => event_loop.exit(),
                    KeyCode::F5 => {
                        let step = if state.modifiers.shift_key() { -1 } else { 1 };
                        state.switch_technique(step);
                    }
                    KeyCode::F7 => {
                        let step = if state.modifiers.shift_key() { -1 } else { 1 };
                        state.cycle_camera(step);
                    }
                    KeyCode::F4 => state.reload_shaders(),
                    KeyCode::F9 => state.screenshot(),
                    KeyCode::F11 => state.start_sweep(),
                    KeyCode::Enter | KeyCode::NumpadEnter if state.modifiers.alt_key() => {
                        state.toggle_fullscreen()
                    }
                    KeyCode::KeyO => state.toggle_orbit(),
                    KeyCode::Space => {
                        state.paused = !state.paused;
                        println!(
                            "animation {}",
                            if state.paused { "paused" } else { "running" }
                        );
                    }
                    KeyCode::KeyH => println!("{WINDOW_KEYS}"),

                    KeyCode::KeyE => state.switch_scene(&self.packs, 1),
                    KeyCode::KeyQ => state.switch_scene(&self.packs, -1),
                    KeyCode::F1 | KeyCode::F2 | KeyCode::F3 | KeyCode::F6 | KeyCode::F8 => {
                        use crate::renderer::debug::{self, DebugKey};
                        let key = match code {
                            KeyCode::F1 => DebugKey::Wireframe,
                            KeyCode::F2 => DebugKey::Boxes,
                            KeyCode::F3 => DebugKey::LightVolumes,
                            KeyCode::F6 => DebugKey::VertexProperties,
                            _ => DebugKey::Buffers,
                        };
                        let step = if state.modifiers.shift_key() { -1 } else { 1 };
                        let mut settings = state.settings;
                        let (current, technique) =
                            (settings.grid.debug_view, state.renderer.technique());
                        settings.grid.debug_view =
                            debug::view_for_key(key, current, technique, step);
                        state.set_settings(settings);
                        let view = state.settings.grid.debug_view;
                        println!("{}", debug::line_of(view, state.renderer.as_ref()));
                    }
                    _ => {}
                }
            }
            WindowEvent::RedrawRequested => state.frame(),
            _ => {}
        }
    }

    fn device_event(&mut self, _event_loop: &ActiveEventLoop, _id: DeviceId, event: DeviceEvent) {
        if let (Some(state), DeviceEvent::MouseMotion { delta }) = (self.state.as_mut(), event) {
            state.input.mouse_dx += delta.0;
            state.input.mouse_dy += delta.1;
        }
    }

    fn about_to_wait(&mut self, event_loop: &ActiveEventLoop) {
        let Some(state) = &self.state else {
            return;
        };
        if state.sweep.is_some() {
            // A few frames a second while the sweep measures: the window waits in between
            // instead of spinning on the CPU the sweep is timing.
            let next = state.last_sweep_frame + SWEEP_FRAME_INTERVAL;
            if Instant::now() >= next {
                state.window.request_redraw();
            }
            event_loop.set_control_flow(ControlFlow::WaitUntil(next.max(Instant::now())));
        } else {
            event_loop.set_control_flow(ControlFlow::Poll);
            state.window.request_redraw();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn f7_moves_on_from_the_view_shown_and_reaches_the_framing_view() {
        // Two cameras: 0 → 1 → framing → 0, and back.
        assert_eq!(cycle_view(Some(0), 2, 1), Some(1));
        assert_eq!(cycle_view(Some(1), 2, 1), None);
        assert_eq!(cycle_view(None, 2, 1), Some(0));
        assert_eq!(cycle_view(Some(0), 2, -1), None);
        assert_eq!(cycle_view(None, 2, -1), Some(1));
        // One camera: the first press leaves it for the framing view.
        assert_eq!(cycle_view(Some(0), 1, 1), None);
        // No cameras: the framing view stays.
        assert_eq!(cycle_view(None, 0, 1), None);
        assert_eq!(cycle_view(None, 0, -1), None);
    }

    #[test]
    fn shot_names_carry_scene_technique_and_utc_time() {
        // 2026-12-18 21:05:09.042 UTC.
        let at = SystemTime::UNIX_EPOCH + Duration::from_millis(1_797_627_909_042);
        assert_eq!(
            shot_name("show room/1", "deferred-shading", at),
            "show_room_1-deferred-shading-20261218-210509.042.png"
        );
        assert_eq!(civil_from_days(0), (1970, 1, 1));
        assert_eq!(civil_from_days(11_016), (2000, 2, 29));
        assert_eq!(civil_from_days(-1), (1969, 12, 31));
    }

    // Issue 10: the window's load line has the hash time that `player render`'s report has.
    #[test]
    fn the_load_line_states_the_hash_time() {
        let mut t = crate::pack::OpenTimings {
            map: Duration::from_micros(100),
            hash: Some(Duration::from_micros(2500)),
            validate: Duration::from_micros(500),
        };
        let p = Path::new("cache/s.pack");
        assert_eq!(
            open_line(p, &t),
            "opened cache/s.pack in 3.1 ms (map 0.1 ms, hash 2.5 ms, validate 0.5 ms)"
        );
        t.hash = None;
        assert_eq!(
            open_line(p, &t),
            "opened cache/s.pack in 0.6 ms (map 0.1 ms, hash skipped: --no-verify-hash, validate 0.5 ms)"
        );
    }
}
