//! Orbit, pan and zoom of a [`Camera`] around a target point, as an interactive viewer drives it from the
//! mouse: drag to orbit, shift- or middle-drag to pan, wheel to zoom.

use glam::Vec3;

use crate::Camera;

/// A camera on a sphere around `target`: `yaw` about +y (0 looks along -z), `pitch` above the horizon,
/// both in radians, at `distance`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Orbit {
    pub target: Vec3,
    pub distance: f32,
    pub yaw: f32,
    pub pitch: f32,
    pub fov_y: f32,
    /// Radius of the scene around the target, for near and far planes.
    pub scene_radius: f32,
}

impl Orbit {
    /// Radians of orbit per pixel of drag.
    pub const ORBIT_PER_PIXEL: f32 = 0.008;
    /// Pitch stays inside +-89 degrees so the view never flips over the pole.
    pub const MAX_PITCH: f32 = 89.0 * std::f32::consts::PI / 180.0;

    /// The orbit through a camera's eye around its target.
    pub fn from_camera(camera: &Camera, scene_radius: f32) -> Self {
        let offset = camera.eye - camera.target;
        let distance = offset.length().max(1e-4);
        let pitch = (offset.y / distance).clamp(-1.0, 1.0).asin().clamp(-Self::MAX_PITCH, Self::MAX_PITCH);
        let yaw = offset.x.atan2(offset.z);
        Self { target: camera.target, distance, yaw, pitch, fov_y: camera.fov_y, scene_radius: scene_radius.max(1e-3) }
    }

    /// Unit vector from the target to the eye.
    pub fn direction(&self) -> Vec3 {
        Vec3::new(self.yaw.sin() * self.pitch.cos(), self.pitch.sin(), self.yaw.cos() * self.pitch.cos())
    }

    pub fn camera(&self) -> Camera {
        let eye = self.target + self.direction() * self.distance;
        let reach = self.scene_radius * 2.0;
        Camera {
            eye,
            target: self.target,
            up: Vec3::Y,
            fov_y: self.fov_y,
            near: (self.distance - reach).max(self.distance * 0.01).max(1e-4),
            far: self.distance + reach,
        }
    }

    /// Drag by `(dx, dy)` pixels: right turns the view to the right around the target, down raises the
    /// eye.
    pub fn orbit(&mut self, dx: f32, dy: f32) {
        self.yaw -= dx * Self::ORBIT_PER_PIXEL;
        self.pitch = (self.pitch + dy * Self::ORBIT_PER_PIXEL).clamp(-Self::MAX_PITCH, Self::MAX_PITCH);
    }

    /// Drag by `(dx, dy)` pixels in a view `viewport_height` pixels high: the target moves so that the
    /// scene follows the cursor (exactly at the target's depth).
    pub fn pan(&mut self, dx: f32, dy: f32, viewport_height: f32) {
        let world_per_pixel = 2.0 * self.distance * (self.fov_y * 0.5).tan() / viewport_height.max(1.0);
        let forward = -self.direction();
        let right = forward.cross(Vec3::Y).normalize_or(Vec3::X);
        let up = right.cross(forward);
        self.target += (-dx * right + dy * up) * world_per_pixel;
    }

    /// Wheel by `steps` notches (positive: closer), 10% of the distance per notch.
    pub fn zoom(&mut self, steps: f32) {
        let min = self.scene_radius * 0.02;
        let max = self.scene_radius * 50.0;
        self.distance = (self.distance * 0.9f32.powf(steps)).clamp(min, max);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn project(camera: &Camera, p: Vec3, w: f32, h: f32) -> (f32, f32) {
        let clip = camera.projection(w / h) * camera.view() * p.extend(1.0);
        ((clip.x / clip.w + 1.0) * 0.5 * w, (1.0 - clip.y / clip.w) * 0.5 * h)
    }

    #[test]
    fn from_camera_round_trips() {
        let cam = Camera::framing(Vec3::new(-1.0, 0.0, -0.5), Vec3::new(1.0, 1.0, 0.5), 1.5);
        let orbit = Orbit::from_camera(&cam, 1.2);
        let back = orbit.camera();
        assert!((back.eye - cam.eye).length() < 1e-4, "{} vs {}", back.eye, cam.eye);
        assert_eq!(back.target, cam.target);
    }

    #[test]
    fn orbit_keeps_distance_and_clamps_pitch() {
        let mut o = Orbit { target: Vec3::ONE, distance: 2.0, yaw: 0.0, pitch: 0.2, fov_y: 0.7, scene_radius: 1.0 };
        o.orbit(100.0, 0.0);
        assert!(((o.camera().eye - o.target).length() - 2.0).abs() < 1e-5);
        // Dragging right turns the eye to the left (-x) around the target, seen from +z.
        assert!(o.camera().eye.x < o.target.x);
        o.orbit(0.0, 1e5);
        assert!((o.pitch - Orbit::MAX_PITCH).abs() < 1e-6);
        let cam = o.camera();
        assert!(cam.view().is_finite(), "no degenerate view at the pole");
    }

    #[test]
    fn pan_moves_the_target_point_with_the_cursor() {
        let mut o = Orbit { target: Vec3::ZERO, distance: 3.0, yaw: 0.6, pitch: 0.4, fov_y: 0.8, scene_radius: 1.0 };
        let (w, h) = (800.0, 600.0);
        let p = Vec3::ZERO;
        let before = project(&o.camera(), p, w, h);
        o.pan(40.0, -25.0, h);
        let after = project(&o.camera(), p, w, h);
        assert!((after.0 - before.0 - 40.0).abs() < 0.5, "{before:?} -> {after:?}");
        assert!((after.1 - before.1 + 25.0).abs() < 0.5, "{before:?} -> {after:?}");
    }

    #[test]
    fn zoom_scales_the_distance_within_limits() {
        let mut o = Orbit { target: Vec3::ZERO, distance: 2.0, yaw: 0.0, pitch: 0.0, fov_y: 0.8, scene_radius: 1.0 };
        o.zoom(1.0);
        assert!((o.distance - 1.8).abs() < 1e-5);
        o.zoom(-2.0);
        assert!((o.distance - 1.8 / 0.81).abs() < 1e-4);
        o.zoom(1000.0);
        assert!((o.distance - 0.02).abs() < 1e-6);
        let cam = o.camera();
        assert!(cam.near > 0.0 && cam.far > cam.near);
    }
}
