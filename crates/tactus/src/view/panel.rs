//! The side panel of `tactus view` (egui): rates, counts, the felt force and torque plotted live, and
//! per-body material sliders; and the overlay over the scene that shows where the device holds the
//! proxy.

use egui::{Color32, Pos2, Stroke};
use glam::Vec3;
use tactus_core::MatterState;
use tactus_haptics::Pose;
use tactus_render::Camera;

use super::gesture::project;
use super::session::{BodyMaterial, Command, History, Snapshot};

/// What the user asked for in the panel this frame.
#[derive(Clone, Debug, PartialEq)]
pub enum PanelAction {
    Send(Command),
    ResetCamera,
}

/// Slider values of one body (what the user set; sent when changed).
#[derive(Clone, Debug, PartialEq)]
struct Slider {
    viscosity: f32,
    young_modulus: f32,
}

/// The panel's own state.
pub struct Panel {
    /// Mouse gestures drive the proxy (true) or the camera.
    pub mouse_drives_proxy: bool,
    /// Whether the mouse can drive a proxy at all (no `--device`).
    pointer: bool,
    sliders: Vec<Slider>,
}

/// The window's frames as the panel shows them.
pub struct FrameInfo {
    /// Time to draw a frame, ms (smoothed).
    pub ms: f64,
    /// Frames drawn per second, measured.
    pub fps: f64,
    /// The pacing's frame rate and render scale (docs/rendering.md, *Frame pacing*).
    pub paced_fps: f64,
    pub scale: f32,
}

/// Width of the panel, points.
pub const PANEL_WIDTH: f32 = 300.0;

impl Panel {
    pub fn new(pointer: bool) -> Self {
        Self { mouse_drives_proxy: pointer, pointer, sliders: Vec::new() }
    }

    /// Slider values from the world's materials (at start and after a reset).
    pub fn sync_materials(&mut self, materials: &[BodyMaterial]) {
        self.sliders = materials.iter().map(|m| Slider { viscosity: m.viscosity, young_modulus: m.young_modulus }).collect();
    }
}

const AXIS_COLORS: [Color32; 3] = [Color32::from_rgb(230, 80, 70), Color32::from_rgb(90, 190, 90), Color32::from_rgb(90, 140, 240)];

/// Draws the panel; returns what was asked.
pub fn show(ui: &mut egui::Ui, panel: &mut Panel, s: &Snapshot, frame: &FrameInfo, adapter: &str) -> Vec<PanelAction> {
    let mut actions = Vec::new();
    egui::Panel::right("tactus-panel").resizable(false).default_size(PANEL_WIDTH).show(ui, |ui| {
        egui::ScrollArea::vertical().show(ui, |ui| {
            ui.heading("tactus");
            ui.horizontal(|ui| {
                let label = if s.paused { "Run" } else { "Pause" };
                if ui.button(label).on_hover_text("Space").clicked() {
                    actions.push(PanelAction::Send(Command::Pause(!s.paused)));
                }
                if ui.add_enabled(s.paused, egui::Button::new("Step")).on_hover_text("N or →").clicked() {
                    actions.push(PanelAction::Send(Command::Step));
                }
                if ui.button("Reset").on_hover_text("R").clicked() {
                    actions.push(PanelAction::Send(Command::Reset));
                }
                if ui.button("View").on_hover_text("F: the starting camera").clicked() {
                    actions.push(PanelAction::ResetCamera);
                }
            });
            if let Some(e) = &s.error {
                ui.colored_label(Color32::from_rgb(240, 110, 90), e);
            }
            ui.separator();
            egui::Grid::new("stats").num_columns(2).striped(true).show(ui, |ui| {
                let row = |ui: &mut egui::Ui, k: &str, v: String| {
                    ui.label(k);
                    ui.monospace(v);
                    ui.end_row();
                };
                row(ui, "time", format!("{:.3} s (step {})", s.time, s.step));
                row(ui, "dt", format!("{:.3} ms", s.dt * 1e3));
                row(ui, "steps/s", if s.paused { "paused".into() } else { format!("{:.0}", s.steps_per_second) });
                row(ui, "real time ×", if s.paused { "-".into() } else { format!("{:.2}", s.real_time_factor) });
                row(ui, "frame", format!("{:.1} ms, {:.1} fps", frame.ms, frame.fps));
                row(ui, "  paced to", format!("{:.1} fps, scale {:.2}", frame.paced_fps, frame.scale));
                match &s.device {
                    Some(d) => row(ui, "haptic loop", format!("{:.0} Hz ({d})", s.haptic_rate_hz)),
                    None => row(ui, "haptic loop", "no proxy".into()),
                }
                if let Some(sched) = &s.haptic_scheduling {
                    row(ui, "  scheduling", sched.clone());
                }
                let [fluid, deformable, rigid, fixed] = s.counts;
                row(ui, "particles", format!("{}", fluid + deformable + rigid + fixed));
                row(ui, "  fluid / deform.", format!("{fluid} / {deformable}"));
                row(ui, "  rigid / static", format!("{rigid} / {fixed}"));
            });
            ui.small(format!("GPU: {adapter}"));
            ui.separator();
            if let Some(p) = &s.proxy {
                ui.strong(format!("proxy: {}", s.materials.get(p.body).map_or("?", |m| m.name.as_str())));
                let (f, t) = (p.felt.force, p.felt.torque);
                ui.monospace(format!("felt |F| {:6.2} N   |τ| {:6.3} N·m", f.length(), t.length()));
                plot(ui, &s.history, "force, N", |w| w.force);
                plot(ui, &s.history, "torque, N·m", |w| w.torque);
                if panel.pointer {
                    ui.horizontal(|ui| {
                        ui.label("mouse drives");
                        ui.radio_value(&mut panel.mouse_drives_proxy, true, "proxy");
                        ui.radio_value(&mut panel.mouse_drives_proxy, false, "camera");
                    });
                }
            } else {
                ui.label("no proxy: give the scene a [haptics] table or use --proxy NAME");
            }
            ui.separator();
            ui.strong("materials");
            if let Some(r) = &s.refused {
                ui.colored_label(Color32::from_rgb(240, 170, 60), r);
            }
            for (i, m) in s.materials.iter().enumerate() {
                let Some(slider) = panel.sliders.get_mut(i) else { continue };
                if m.state == MatterState::Static {
                    continue;
                }
                ui.collapsing(format!("{} ({}, {} particles)", m.name, m.state.name(), m.particles), |ui| {
                    let top = (m.max_viscosity * 0.99).min(1.0e4);
                    let r = ui.add(egui::Slider::new(&mut slider.viscosity, 0.0..=top).logarithmic(true).smallest_positive(1e-3).text("μ, Pa·s"));
                    if r.changed() {
                        actions.push(PanelAction::Send(Command::SetViscosity { body: i, viscosity: slider.viscosity }));
                    }
                    if m.state == MatterState::Deformable {
                        let hi = m.max_young_modulus * 0.99;
                        let r = ui.add(egui::Slider::new(&mut slider.young_modulus, (hi * 1e-3)..=hi).logarithmic(true).text("E, Pa"));
                        if r.changed() {
                            actions.push(PanelAction::Send(Command::SetYoungModulus { body: i, young_modulus: slider.young_modulus }));
                        }
                        ui.small(format!("ν = {:.2}; E ≤ {:.3e} Pa and μ ≤ {:.3e} Pa·s keep dt stable", m.poisson_ratio, m.max_young_modulus, m.max_viscosity));
                    } else {
                        ui.small(format!("μ ≤ {:.3e} Pa·s keeps dt stable", m.max_viscosity));
                    }
                });
            }
            ui.separator();
            ui.collapsing("controls", |ui| {
                ui.small("proxy: drag moves it in the view plane, wheel in depth, right-drag turns it");
                ui.small("camera: middle-drag orbits, Shift+middle pans, Ctrl+wheel zooms (Alt or Tab: mouse on the camera)");
                ui.small("keys: Space pause, N step, R reset, F home view, Tab mouse mode, Esc quit");
            });
        });
    });
    actions
}

/// The last samples of one wrench part as three lines (x red, y green, z blue), scaled to their
/// largest magnitude.
fn plot(ui: &mut egui::Ui, history: &History, title: &str, part: impl Fn(&super::session::WrenchSample) -> Vec3) {
    let width = ui.available_width();
    let (response, painter) = ui.allocate_painter(egui::vec2(width, 90.0), egui::Sense::hover());
    let rect = response.rect;
    painter.rect_filled(rect, 2.0, Color32::from_gray(22));
    let samples: Vec<(f64, Vec3)> = history.iter().map(|w| (w.time, part(w))).collect();
    let peak = samples.iter().map(|(_, v)| v.abs().max_element()).fold(0.0f32, f32::max);
    let scale = if peak > 0.0 { peak * 1.1 } else { 1.0 };
    painter.line_segment([Pos2::new(rect.left(), rect.center().y), Pos2::new(rect.right(), rect.center().y)], Stroke::new(1.0, Color32::from_gray(60)));
    if let (Some(first), Some(last)) = (samples.first(), samples.last()) {
        let span = (last.0 - first.0).max(1e-6);
        for (axis, color) in AXIS_COLORS.iter().enumerate() {
            let points = envelope(samples.iter().map(|(t, v)| {
                let x = rect.left() + ((t - first.0) / span) as f32 * rect.width();
                let y = rect.center().y - v[axis] / scale * rect.height() * 0.5;
                Pos2::new(x, y)
            }));
            painter.line(points, Stroke::new(1.2, *color));
        }
    }
    let font = egui::FontId::proportional(11.0);
    painter.text(rect.left_top() + egui::vec2(4.0, 2.0), egui::Align2::LEFT_TOP, format!("{title} (x y z), ±{scale:.3}"), font.clone(), Color32::from_gray(200));
    let seconds = match (samples.first(), samples.last()) {
        (Some(a), Some(b)) => b.0 - a.0,
        _ => 0.0,
    };
    painter.text(rect.right_bottom() - egui::vec2(4.0, 2.0), egui::Align2::RIGHT_BOTTOM, format!("last {seconds:.1} s"), font, Color32::from_gray(150));
}

/// A line's points (x increasing) reduced to at most two a pixel column: each column's lowest and
/// highest point, in the order they came. The line looks the same (the column's vertical extent is
/// drawn either way) with about 2 x width points instead of one a sample: 4096 samples a line made
/// the panel's six plot lines the most of a software-rendered panel's triangles.
fn envelope(points: impl Iterator<Item = Pos2>) -> Vec<Pos2> {
    let mut out = Vec::new();
    // The current column, and its lowest and highest point with their order of arrival.
    let mut column: Option<(i64, (usize, Pos2), (usize, Pos2))> = None;
    let flush = |out: &mut Vec<Pos2>, (_, lo, hi): (i64, (usize, Pos2), (usize, Pos2))| {
        let (a, b) = if lo.0 <= hi.0 { (lo, hi) } else { (hi, lo) };
        out.push(a.1);
        if b.0 != a.0 {
            out.push(b.1);
        }
    };
    for (i, p) in points.enumerate() {
        let c = p.x.floor() as i64;
        match &mut column {
            Some((col, lo, hi)) if *col == c => {
                if p.y < lo.1.y {
                    *lo = (i, p);
                }
                if p.y > hi.1.y {
                    *hi = (i, p);
                }
            }
            _ => {
                if let Some(done) = column.take() {
                    flush(&mut out, done);
                }
                column = Some((c, (i, p), (i, p)));
            }
        }
    }
    if let Some(done) = column {
        flush(&mut out, done);
    }
    out
}

/// Markers over the scene: the proxy's centre, the device handle and the pointer's target, joined by
/// the coupling spring (a line from the proxy to the handle).
pub struct Overlay {
    proxy: Option<(Vec3, Vec3)>,
    target: Option<Vec3>,
    camera: Camera,
}

impl Overlay {
    pub fn new(s: &Snapshot, camera: &Camera, target: Option<Pose>) -> Self {
        Self {
            proxy: s.proxy.map(|p| (p.pose.position.as_vec3(), p.device_pose.position.as_vec3())),
            target: target.filter(|_| s.proxy.is_some()).map(|t| t.position.as_vec3()),
            camera: *camera,
        }
    }

    /// Draws in the background layer, under the panel. `size`: the window in pixels.
    pub fn draw(&self, ui: &egui::Ui, size: (u32, u32)) {
        let ctx = ui.ctx();
        let ppp = ctx.pixels_per_point();
        let painter = ctx.layer_painter(egui::LayerId::background());
        let (w, h) = (size.0 as f32, size.1 as f32);
        let at = |p: Vec3| {
            let (x, y) = project(&self.camera, p, w, h);
            Pos2::new(x / ppp, y / ppp)
        };
        let visible = |p: Vec3| (self.camera.view() * p.extend(1.0)).z < -self.camera.near;
        if let Some((proxy, handle)) = self.proxy {
            if visible(proxy) && visible(handle) {
                let (a, b) = (at(proxy), at(handle));
                painter.line_segment([a, b], Stroke::new(1.5, Color32::from_rgba_unmultiplied(255, 220, 90, 200)));
                painter.circle_stroke(b, 6.0, Stroke::new(1.5, Color32::from_rgb(255, 220, 90)));
                painter.circle_filled(a, 2.5, Color32::from_rgb(255, 220, 90));
            }
        }
        if let Some(t) = self.target.filter(|&t| visible(t)) {
            let c = at(t);
            let stroke = Stroke::new(1.0, Color32::from_rgba_unmultiplied(255, 255, 255, 160));
            painter.line_segment([c - egui::vec2(9.0, 0.0), c + egui::vec2(9.0, 0.0)], stroke);
            painter.line_segment([c - egui::vec2(0.0, 9.0), c + egui::vec2(0.0, 9.0)], stroke);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_plot_envelope_keeps_each_pixel_columns_extremes_in_order() {
        // 4096 samples of a sine over 280 pixels: at most 2 points a column, and every column's
        // highest and lowest sample kept exactly.
        let width = 280.0;
        let pts: Vec<Pos2> = (0..4096).map(|i| Pos2::new(i as f32 / 4096.0 * width, (i as f32 * 0.05).sin() * 40.0)).collect();
        let env = envelope(pts.iter().copied());
        assert!(env.len() <= 2 * width as usize && env.len() >= width as usize, "{} points", env.len());
        assert!(env.windows(2).all(|w| w[1].x >= w[0].x), "in order");
        for c in 0..width as i64 {
            let col: Vec<f32> = pts.iter().filter(|p| p.x.floor() as i64 == c).map(|p| p.y).collect();
            let kept: Vec<f32> = env.iter().filter(|p| p.x.floor() as i64 == c).map(|p| p.y).collect();
            let (lo, hi) = col.iter().fold((f32::MAX, f32::MIN), |(a, b), &y| (a.min(y), b.max(y)));
            assert!(kept.contains(&lo) && kept.contains(&hi), "column {c}: {kept:?} against {lo}..{hi}");
        }
        // Fewer samples than pixels: all kept.
        let few: Vec<Pos2> = (0..50).map(|i| Pos2::new(i as f32 * 5.0, i as f32)).collect();
        assert_eq!(envelope(few.iter().copied()), few);
    }
}
