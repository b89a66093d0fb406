//! Mouse gestures of `tactus view` turned into a target pose for the proxy (the 6-DoF pseudo-device):
//! a drag moves the target in the view plane so that it follows the cursor at its own depth, the wheel
//! moves it in depth along the line of sight, a right-drag turns it about the view's up and right
//! axes.

use glam::{DVec3, Vec3};
use tactus_haptics::pointer::rotate_about;
use tactus_haptics::Pose;
use tactus_render::Camera;

/// Radians of proxy rotation per pixel of right-drag.
pub const ROTATE_PER_PIXEL: f64 = 0.01;

/// The camera's unit axes in the world: right, up, forward (towards the target).
pub fn view_axes(camera: &Camera) -> (DVec3, DVec3, DVec3) {
    let forward = (camera.target - camera.eye).as_dvec3().normalize_or(DVec3::NEG_Z);
    let right = forward.cross(camera.up.as_dvec3()).normalize_or(DVec3::X);
    let up = right.cross(forward);
    (right, up, forward)
}

/// World length of one pixel at `point`'s depth in a view `viewport_height` pixels high.
pub fn world_per_pixel(camera: &Camera, viewport_height: f32, point: DVec3) -> f64 {
    let (_, _, forward) = view_axes(camera);
    let depth = (point - camera.eye.as_dvec3()).dot(forward).max(camera.near as f64);
    2.0 * depth * (camera.fov_y as f64 * 0.5).tan() / viewport_height.max(1.0) as f64
}

/// `pose` moved by a drag of `(dx, dy)` pixels (x right, y down): its projection follows the cursor,
/// its depth stays.
pub fn drag(camera: &Camera, viewport_height: f32, pose: Pose, dx: f32, dy: f32) -> Pose {
    let (right, up, _) = view_axes(camera);
    let s = world_per_pixel(camera, viewport_height, pose.position);
    Pose { position: pose.position + (right * dx as f64 - up * dy as f64) * s, orientation: pose.orientation }
}

/// `pose` pushed `distance` metres away from the eye along the line of sight through it (negative:
/// towards the eye). It never passes the near plane.
pub fn push(camera: &Camera, pose: Pose, distance: f64) -> Pose {
    let eye = camera.eye.as_dvec3();
    let ray = (pose.position - eye).normalize_or(view_axes(camera).2);
    let depth = (pose.position - eye).length();
    let new_depth = (depth + distance).max(camera.near as f64 * 1.5);
    Pose { position: eye + ray * new_depth, orientation: pose.orientation }
}

/// `pose` turned by a right-drag of `(dx, dy)` pixels: dragging right turns it about the view's up axis
/// (its front swings right), dragging down tips it about the view's right axis (its top towards the
/// viewer).
pub fn rotate(camera: &Camera, pose: Pose, dx: f32, dy: f32) -> Pose {
    let (right, up, _) = view_axes(camera);
    let q = rotate_about(pose.orientation, up, dx as f64 * ROTATE_PER_PIXEL);
    let q = rotate_about(q, right, dy as f64 * ROTATE_PER_PIXEL);
    Pose { position: pose.position, orientation: q }
}

/// Where the proxy's target goes when the wheel turns `notches` (positive: away from the viewer), each
/// notch `step` metres.
pub fn wheel(camera: &Camera, pose: Pose, notches: f32, step: f64) -> Pose {
    push(camera, pose, notches as f64 * step)
}

/// Wheel distance per notch for a scene of particle spacing `spacing`: two spacings.
pub fn wheel_step(spacing: f32) -> f64 {
    2.0 * spacing as f64
}

/// Pixel coordinates of a world point (x right, y down), for tests and overlays.
pub fn project(camera: &Camera, p: Vec3, width: f32, height: f32) -> (f32, f32) {
    let clip = camera.projection(width / height) * camera.view() * p.extend(1.0);
    ((clip.x / clip.w + 1.0) * 0.5 * width, (1.0 - clip.y / clip.w) * 0.5 * height)
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DQuat;

    fn camera() -> Camera {
        Camera { eye: Vec3::new(0.8, 0.6, 1.2), target: Vec3::new(0.0, 0.1, 0.0), up: Vec3::Y, fov_y: 0.8, near: 0.05, far: 10.0 }
    }

    #[test]
    fn drag_follows_the_cursor_at_the_proxys_depth() {
        let cam = camera();
        let (w, h) = (1000.0, 640.0);
        let start = Pose { position: DVec3::new(0.1, 0.2, -0.1), orientation: DQuat::IDENTITY };
        let before = project(&cam, start.position.as_vec3(), w, h);
        let moved = drag(&cam, h, start, 37.0, -21.0);
        let after = project(&cam, moved.position.as_vec3(), w, h);
        assert!((after.0 - before.0 - 37.0).abs() < 0.05, "{before:?} -> {after:?}");
        assert!((after.1 - before.1 + 21.0).abs() < 0.05, "{before:?} -> {after:?}");
        let (_, _, fwd) = view_axes(&cam);
        let depth = |p: DVec3| (p - cam.eye.as_dvec3()).dot(fwd);
        assert!((depth(moved.position) - depth(start.position)).abs() < 1e-9, "depth unchanged");
        assert_eq!(moved.orientation, start.orientation);
    }

    #[test]
    fn wheel_moves_along_the_line_of_sight_and_stops_at_the_near_plane() {
        let cam = camera();
        let (w, h) = (1000.0, 640.0);
        let start = Pose { position: DVec3::new(0.1, 0.2, -0.1), orientation: DQuat::IDENTITY };
        let p = wheel(&cam, start, 3.0, 0.04);
        let eye = cam.eye.as_dvec3();
        assert!(((p.position - eye).length() - (start.position - eye).length() - 0.12).abs() < 1e-9);
        // Same pixel: the target slides along the ray under the cursor.
        let (a, b) = (project(&cam, start.position.as_vec3(), w, h), project(&cam, p.position.as_vec3(), w, h));
        assert!((a.0 - b.0).abs() < 0.05 && (a.1 - b.1).abs() < 0.05, "{a:?} vs {b:?}");
        let near = wheel(&cam, start, -1000.0, 0.04);
        assert!((near.position - eye).length() >= cam.near as f64 * 1.5 - 1e-9);
    }

    #[test]
    fn right_drag_turns_about_the_view_axes() {
        let cam = camera();
        let (right, up, _) = view_axes(&cam);
        let start = Pose { position: DVec3::ZERO, orientation: DQuat::IDENTITY };
        let turned = rotate(&cam, start, 50.0, 0.0);
        let (axis, angle) = turned.orientation.to_axis_angle();
        assert!((angle - 0.5).abs() < 1e-9, "{angle}");
        assert!((axis - up).length() < 1e-9, "about the view's up axis: {axis}");
        let tipped = rotate(&cam, start, 0.0, -30.0);
        let (axis, angle) = tipped.orientation.to_axis_angle();
        assert!((angle - 0.3).abs() < 1e-9 && (axis + right).length() < 1e-9, "{axis} {angle}");
        assert_eq!(turned.position, start.position);
    }
}
