//! The window's heads-up display: egui, drawn by egui-wgpu over the frame, toggled with Tab.
//!
//! It shows what the title bar shows and more: the technique, CPU and GPU frame times (smoothed,
//! with a history graph of the last [`HISTORY`] frames), each pass's GPU time, the frame's
//! counters, the light grid's counters where the technique has one, the render targets' bytes,
//! the camera and its speed, the scene's features, the last message (an error: a scene that did
//! not open, shaders that did not compile) and the keys. Its controls change the precision
//! settings (inferred scale, G-buffer normal encoding, light-buffer format) and the count of a
//! generated light grid live: [`Hud::paint`] returns what changed, the window rebuilds the
//! renderer or the lights, and the numbers follow.

use std::collections::VecDeque;

use winit::event::WindowEvent;
use winit::window::Window;

use crate::cull::Counters;
use crate::gpu::GpuContext;
use crate::renderer::light_grid::GridCounters;
use crate::renderer::settings::{LightFormat, NormalEncoding};
use crate::renderer::{GBufferSettings, PassTiming, Technique};

/// Frames the time graphs hold.
pub const HISTORY: usize = 240;

/// The most lights the HUD's light-grid control generates (the bench's limit is higher; at
/// interactive rates on a CPU rasteriser a thousand is already slow).
pub const MAX_GENERATED_LIGHTS: u32 = 4096;

/// What one frame shows.
pub struct HudFrame<'a> {
    pub scene: &'a str,
    pub technique: Technique,
    /// CPU time between frames, milliseconds.
    pub cpu_ms: f64,
    /// The last frame's passes with timings (empty until the first timings arrive).
    pub passes: &'a [PassTiming],
    pub counters: &'a Counters,
    pub grid: Option<GridCounters>,
    pub target_bytes: u64,
    pub camera: &'a str,
    /// Flight speed, metres per second.
    pub speed: f64,
    /// `shadelab_format::features` bits of the scene.
    pub features: u32,
    pub paused: bool,
    pub headlight: bool,
    /// The last error worth showing (a scene that failed to open, shaders that failed).
    pub message: Option<&'a str>,
    /// The last outcome worth showing that is not an error (a finished light sweep).
    pub notice: Option<&'a str>,
    /// The debug view shown (F1, F2, F3, F6, F8), in words; `None` for the lit picture.
    pub debug_view: Option<String>,
    /// F11's light sweep while it runs: shown even when the HUD is hidden.
    pub sweep: Option<&'a SweepProgress>,
    pub keys: &'a str,
}

/// A running light sweep's progress (see [`crate::sweep`]).
#[derive(Debug, Clone, PartialEq)]
pub struct SweepProgress {
    /// Steps done and steps in all (0 until counted).
    pub done: u64,
    pub all: u64,
    /// The step running (`deferred-shading · 16 lights`).
    pub step: String,
    /// Since it started.
    pub seconds: f64,
    /// Where its files go.
    pub out: std::path::PathBuf,
}

/// The settings the HUD's controls change.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HudControls {
    pub settings: GBufferSettings,
    /// Lights of a generated grid added to the scene's own (0: the scene's lights only).
    pub generated_lights: u32,
}

/// A time series with exponential smoothing.
#[derive(Debug, Default)]
struct History {
    values: VecDeque<f32>,
    smoothed: Option<f64>,
}

impl History {
    fn push(&mut self, v: f64) {
        if !v.is_finite() {
            return;
        }
        self.smoothed = Some(match self.smoothed {
            Some(s) => 0.9 * s + 0.1 * v,
            None => v,
        });
        if self.values.len() == HISTORY {
            self.values.pop_front();
        }
        self.values.push_back(v as f32);
    }

    fn max(&self) -> f32 {
        self.values.iter().copied().fold(0.0, f32::max)
    }
}

/// The HUD: egui's context, its winit input state and its wgpu renderer for the surface format.
pub struct Hud {
    egui: egui::Context,
    input: egui_winit::State,
    renderer: egui_wgpu::Renderer,
    pub visible: bool,
    /// False until the first pass ran: egui lays a new window out in an invisible pass first.
    laid_out: bool,
    cpu: History,
    gpu: History,
}

impl Hud {
    pub fn new(window: &Window, ctx: &GpuContext, format: wgpu::TextureFormat) -> Hud {
        let egui = egui::Context::default();
        let input = egui_winit::State::new(
            egui.clone(),
            egui::ViewportId::ROOT,
            window,
            Some(window.scale_factor() as f32),
            None,
            Some(ctx.device.limits().max_texture_dimension_2d as usize),
        );
        let renderer = egui_wgpu::Renderer::new(
            &ctx.device,
            format,
            egui_wgpu::RendererOptions {
                msaa_samples: 1,
                ..Default::default()
            },
        );
        Hud {
            egui,
            input,
            renderer,
            visible: false,
            laid_out: false,
            cpu: History::default(),
            gpu: History::default(),
        }
    }

    /// Passes a window event to egui; true when egui used it (a click on the HUD, a drag of a
    /// slider), so the window should not act on it too.
    pub fn on_event(&mut self, window: &Window, event: &WindowEvent) -> bool {
        if !self.visible {
            return false;
        }
        self.input.on_window_event(window, event).consumed
    }

    /// Records this frame's times (also while hidden, so the graph is full when shown).
    pub fn record(&mut self, cpu_ms: f64, passes: &[PassTiming]) {
        self.cpu.push(cpu_ms);
        if !passes.is_empty() {
            self.gpu.push(passes.iter().map(|p| p.gpu_ms).sum());
        }
    }

    /// Draws the HUD over `target` (the surface texture, of the format given to [`Hud::new`])
    /// when it is visible, and returns the controls as the user left them.
    pub fn paint(
        &mut self,
        window: &Window,
        ctx: &GpuContext,
        target: &wgpu::TextureView,
        size: [u32; 2],
        frame: &HudFrame<'_>,
        controls: HudControls,
    ) -> HudControls {
        if !self.visible && frame.sweep.is_none() {
            return controls;
        }
        let mut out = controls;
        let (cpu, gpu, visible) = (&self.cpu, &self.gpu, self.visible);
        let mut run = |egui: &egui::Context, raw: egui::RawInput| {
            egui.run_pass(raw, |c| {
                if let Some(sweep) = frame.sweep {
                    egui::Window::new("light sweep (F11)")
                        .default_pos([360.0, 8.0])
                        .default_width(320.0)
                        .show(c, |ui| sweep_contents(ui, sweep));
                }
                if visible {
                    egui::Window::new("shadelab")
                        .default_pos([8.0, 8.0])
                        .default_width(330.0)
                        .show(c, |ui| contents(ui, frame, cpu, gpu, &mut out));
                }
            })
        };
        if !self.laid_out {
            // The first pass only sizes the window (it is drawn invisible): run it here, so
            // the first frame shown (and an F9 of it) has the HUD. Its textures are kept.
            self.laid_out = true;
            let first = run(&self.egui, self.input.take_egui_input(window));
            for (id, deltas) in &first.textures_delta.set {
                for delta in deltas {
                    self.renderer
                        .update_texture(&ctx.device, &ctx.queue, *id, delta);
                }
            }
        }
        let full = run(&self.egui, self.input.take_egui_input(window));
        self.input
            .handle_platform_output(window, full.platform_output);
        let primitives = self.egui.tessellate(full.shapes, full.pixels_per_point);
        let screen = egui_wgpu::ScreenDescriptor {
            size_in_pixels: size,
            pixels_per_point: full.pixels_per_point,
        };
        for (id, deltas) in &full.textures_delta.set {
            for delta in deltas {
                self.renderer
                    .update_texture(&ctx.device, &ctx.queue, *id, delta);
            }
        }
        let mut encoder = ctx
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("hud") });
        let extra = self.renderer.update_buffers(
            &ctx.device,
            &ctx.queue,
            &mut encoder,
            &primitives,
            &screen,
        );
        {
            let pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("hud pass"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: target,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Load,
                        store: wgpu::StoreOp::Store,
                    },
                })],
                depth_stencil_attachment: None,
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            let mut pass = pass.forget_lifetime();
            self.renderer.render(&mut pass, &primitives, &screen);
        }
        ctx.queue
            .submit(extra.into_iter().chain([encoder.finish()]));
        for id in &full.textures_delta.free {
            self.renderer.free_texture(id);
        }
        out
    }
}

fn contents(
    ui: &mut egui::Ui,
    f: &HudFrame<'_>,
    cpu: &History,
    gpu: &History,
    controls: &mut HudControls,
) {
    ui.label(egui::RichText::new(format!("{} — {}", f.scene, f.technique.name())).strong());
    let ms = |h: &History| h.smoothed.map_or("–".into(), |v| format!("{v:.1} ms"));
    ui.label(format!(
        "frame: CPU {} · GPU {}{}",
        ms(cpu),
        ms(gpu),
        if f.paused { " · animation paused" } else { "" }
    ));
    graph(ui, cpu, gpu);
    if let Some(v) = &f.debug_view {
        ui.label(egui::RichText::new(v).color(egui::Color32::from_rgb(140, 200, 255)));
    }
    egui::CollapsingHeader::new("GPU passes")
        .default_open(true)
        .show(ui, |ui| {
            if f.passes.is_empty() {
                ui.label("no timings yet (or the adapter has no timestamp queries)");
            }
            for p in f.passes {
                ui.label(format!("{:<22} {:>8.2} ms", p.name, p.gpu_ms));
            }
        });
    egui::CollapsingHeader::new("counters")
        .default_open(true)
        .show(ui, |ui| {
            let c = f.counters;
            ui.label(format!(
                "instances {}/{} visible, {}",
                c.instances_visible,
                c.instances_total,
                shadelab_format::count(c.draw_calls, "draw call", "draw calls")
            ));
            ui.label(format!(
                "{}, {}",
                shadelab_format::count(c.triangles, "triangle", "triangles"),
                shadelab_format::count(c.vertices, "vertex", "vertices")
            ));
            ui.label(format!(
                "lights {}/{} in view{}",
                c.lights_in_view,
                c.lights_total,
                if f.headlight { " (headlight)" } else { "" }
            ));
            if let Some(g) = &f.grid {
                ui.label(g.line());
            }
            ui.label(format!(
                "render targets {}",
                shadelab_format::size(f.target_bytes)
            ));
        });
    ui.label(format!("camera: {} · {:.2} m/s", f.camera, f.speed));
    // The names `player info` and docs/FEATURES.md use.
    let features = crate::info::feature_names(f.features);
    ui.label(format!(
        "features: {}",
        if features.is_empty() {
            "none".to_string()
        } else {
            features.join(", ")
        }
    ));
    egui::CollapsingHeader::new("settings")
        .default_open(true)
        .show(ui, |ui| {
            // Only the settings the technique shown uses (the others would change nothing).
            let uses = crate::cli::SettingsUse::of(f.technique);
            let s = &mut controls.settings;
            if uses.none() {
                ui.label(format!(
                    "{} has no precision settings (F5 changes technique)",
                    f.technique.name()
                ));
            }
            if uses.inferred_scale {
                ui.add(
                    egui::Slider::new(
                        &mut s.inferred_scale,
                        GBufferSettings::MIN_INFERRED_SCALE..=1.0,
                    )
                    .text("inferred scale"),
                );
            }
            if uses.normals {
                egui::ComboBox::from_label("G-buffer normals")
                    .selected_text(s.normal_encoding.name())
                    .show_ui(ui, |ui| {
                        for e in NormalEncoding::ALL {
                            ui.selectable_value(&mut s.normal_encoding, e, e.name());
                        }
                    });
            }
            if uses.light_buffers {
                egui::ComboBox::from_label("light buffers")
                    .selected_text(s.light_format.name())
                    .show_ui(ui, |ui| {
                        for l in LightFormat::ALL {
                            ui.selectable_value(&mut s.light_format, l, l.name());
                        }
                    });
            }
            ui.add(
                egui::Slider::new(&mut controls.generated_lights, 0..=MAX_GENERATED_LIGHTS)
                    .logarithmic(true)
                    .text("generated lights"),
            );
        });
    if let Some(m) = f.message {
        ui.colored_label(egui::Color32::from_rgb(255, 120, 100), m);
    }
    if let Some(n) = f.notice {
        ui.label(n);
    }
    egui::CollapsingHeader::new("keys")
        .default_open(false)
        .show(ui, |ui| {
            ui.label(egui::RichText::new(f.keys).monospace());
        });
}

/// F11's progress: a bar, the step, the time so far and where the files go.
fn sweep_contents(ui: &mut egui::Ui, s: &SweepProgress) {
    let fraction = if s.all == 0 {
        0.0
    } else {
        s.done as f32 / s.all as f32
    };
    ui.add(egui::ProgressBar::new(fraction).text(format!("{}/{}", s.done, s.all)));
    ui.label(if s.step.is_empty() {
        "starting (a device of its own, the scene's upload)".to_string()
    } else {
        s.step.clone()
    });
    ui.label(format!(
        "{:.0} s so far · files into {} · the scene is not drawn meanwhile",
        s.seconds,
        s.out.display()
    ));
}

/// The CPU (grey) and GPU (orange) frame times of the last [`HISTORY`] frames.
fn graph(ui: &mut egui::Ui, cpu: &History, gpu: &History) {
    let (rect, _) = ui.allocate_exact_size(egui::vec2(300.0, 48.0), egui::Sense::hover());
    let painter = ui.painter_at(rect);
    painter.rect_filled(rect, 2.0, egui::Color32::from_black_alpha(120));
    let top = cpu.max().max(gpu.max()).max(1.0);
    for (h, colour) in [
        (cpu, egui::Color32::LIGHT_GRAY),
        (gpu, egui::Color32::from_rgb(255, 160, 60)),
    ] {
        let points: Vec<egui::Pos2> = h
            .values
            .iter()
            .enumerate()
            .map(|(i, v)| {
                egui::pos2(
                    rect.left() + rect.width() * i as f32 / (HISTORY - 1) as f32,
                    rect.bottom() - rect.height() * (v / top).clamp(0.0, 1.0),
                )
            })
            .collect();
        if points.len() > 1 {
            painter.add(egui::Shape::line(points, egui::Stroke::new(1.0, colour)));
        }
    }
    painter.text(
        rect.left_top() + egui::vec2(4.0, 2.0),
        egui::Align2::LEFT_TOP,
        format!("{top:.0} ms"),
        egui::FontId::monospace(10.0),
        egui::Color32::WHITE,
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn history_keeps_the_last_frames_and_smooths() {
        let mut h = History::default();
        for i in 0..(HISTORY + 10) {
            h.push(i as f64);
        }
        h.push(f64::NAN);
        assert_eq!(h.values.len(), HISTORY);
        assert_eq!(h.values[0], 10.0);
        assert_eq!(h.max(), (HISTORY + 9) as f32);
        let s = h.smoothed.unwrap();
        assert!(s > 200.0 && s < (HISTORY + 9) as f64, "{s}");
    }
}
