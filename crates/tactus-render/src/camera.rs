use glam::{Mat4, Vec3};

/// A perspective camera. Right-handed, y up; `fov_y` in radians; `near`/`far` are distances along the
/// view axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    pub eye: Vec3,
    pub target: Vec3,
    pub up: Vec3,
    pub fov_y: f32,
    pub near: f32,
    pub far: f32,
}

impl Camera {
    /// Direction from the target towards the eye used by [`Camera::framing`]: in front (+z), a little to
    /// the right and above, so the floor and the front faces of the scene are both in view.
    pub const FRAMING_DIRECTION: Vec3 = Vec3::new(0.45, 0.55, 1.0);

    /// A view that frames the box `bounds_min..bounds_max` whole for an image of `aspect` = width / height:
    /// it looks at the box centre from [`Camera::FRAMING_DIRECTION`], far enough that the bounding sphere
    /// fits the narrower field of view.
    pub fn framing(bounds_min: Vec3, bounds_max: Vec3, aspect: f32) -> Self {
        Self::framing_from(bounds_min, bounds_max, aspect, Self::FRAMING_DIRECTION)
    }

    /// Like [`Camera::framing`], but raises the view (up to nearly top-down) when `occluders` (e.g. the
    /// particles of tank walls) would hide `focus` (the moving particles): of the candidate elevations,
    /// the lowest at which at least [`Camera::MIN_VISIBLE_SHARE`] of the focus silhouette is in sight, else
    /// the one that shows most of it. Visibility is judged on a coarse depth grid with spheres of `radius`.
    /// The azimuth turns towards the front as the view rises, so a top-down view is not rotated.
    pub fn framing_unoccluded(
        bounds_min: Vec3,
        bounds_max: Vec3,
        aspect: f32,
        focus: &[Vec3],
        occluders: &[Vec3],
        radius: f32,
    ) -> Self {
        let base = Self::FRAMING_DIRECTION;
        let base_azimuth = base.x.atan2(base.z);
        let base_elevation = base.y.atan2(base.x.hypot(base.z));
        let candidates: Vec<Camera> = [0.0f32, 12.0, 24.0, 36.0, 48.0, 60.0]
            .iter()
            .map(|&extra| {
                if extra == 0.0 {
                    return Self::framing_from(bounds_min, bounds_max, aspect, base);
                }
                let e = (base_elevation + f32::to_radians(extra)).min(86f32.to_radians());
                let a = base_azimuth * e.cos() / base_elevation.cos();
                let dir = Vec3::new(a.sin() * e.cos(), e.sin(), a.cos() * e.cos());
                Self::framing_from(bounds_min, bounds_max, aspect, dir)
            })
            .collect();
        if focus.is_empty() || occluders.is_empty() {
            return candidates[0];
        }
        let scores: Vec<f32> = candidates.iter().map(|c| c.visible_share(aspect, focus, occluders, radius)).collect();
        let pick = scores.iter().position(|&s| s >= Self::MIN_VISIBLE_SHARE).unwrap_or_else(|| {
            (0..scores.len()).fold(0, |best, i| if scores[i] > scores[best] { i } else { best })
        });
        candidates[pick]
    }

    /// See [`Camera::framing_unoccluded`].
    pub const MIN_VISIBLE_SHARE: f32 = 0.6;

    /// Share of the image cells covered by `focus` spheres where a focus sphere is in front of every
    /// `occluders` sphere (all of `radius`), on a grid 96 cells wide.
    fn visible_share(&self, aspect: f32, focus: &[Vec3], occluders: &[Vec3], radius: f32) -> f32 {
        let (gw, gh) = (96usize, ((96.0 / aspect).round() as usize).clamp(8, 384));
        let view = self.view();
        let proj = self.projection(aspect);
        let cells_per_unit = proj.y_axis.y * 0.5 * gh as f32;
        let splat = |points: &[Vec3]| {
            let mut depth = vec![f32::INFINITY; gw * gh];
            for &p in points {
                let v = view.transform_point3(p);
                let z = -v.z;
                if z <= self.near {
                    continue;
                }
                let clip = proj * v.extend(1.0);
                let (x, y) = ((clip.x / clip.w + 1.0) * 0.5 * gw as f32, (1.0 - clip.y / clip.w) * 0.5 * gh as f32);
                let r = (radius * cells_per_unit / z).max(0.5);
                let (x0, x1) = ((x - r).floor().max(0.0) as usize, ((x + r).ceil().max(0.0) as usize).min(gw));
                let (y0, y1) = ((y - r).floor().max(0.0) as usize, ((y + r).ceil().max(0.0) as usize).min(gh));
                for cy in y0..y1 {
                    for cx in x0..x1 {
                        let d = &mut depth[cy * gw + cx];
                        *d = d.min(z);
                    }
                }
            }
            depth
        };
        let (focus_depth, occluder_depth) = (splat(focus), splat(occluders));
        let covered = focus_depth.iter().filter(|d| d.is_finite()).count();
        let visible = focus_depth.iter().zip(&occluder_depth).filter(|(f, o)| f.is_finite() && f < o).count();
        visible as f32 / covered.max(1) as f32
    }

    fn framing_from(bounds_min: Vec3, bounds_max: Vec3, aspect: f32, direction: Vec3) -> Self {
        let center = (bounds_min + bounds_max) * 0.5;
        let radius = ((bounds_max - bounds_min).length() * 0.5).max(1e-3);
        let fov_y = 40f32.to_radians();
        let aspect = if aspect.is_finite() && aspect > 0.0 { aspect } else { 1.0 };
        let w = direction.normalize();
        let up = if w.y.abs() > 0.999 { Vec3::Z } else { Vec3::Y };
        let right = up.cross(w).normalize();
        let up_img = w.cross(right);
        // The nearest distance at which every corner of the box is inside 95% of the image: a corner q
        // (from the centre) is at depth d - q.w and must satisfy |q.right| <= tan_x (d - q.w), likewise up.
        let tan_y = (fov_y * 0.5).tan() * 0.95;
        let tan_x = tan_y * aspect;
        let mut distance = radius * 0.1;
        for i in 0..8 {
            let corner = Vec3::new(
                if i & 1 == 0 { bounds_min.x } else { bounds_max.x },
                if i & 2 == 0 { bounds_min.y } else { bounds_max.y },
                if i & 4 == 0 { bounds_min.z } else { bounds_max.z },
            );
            let q = corner - center;
            let along = q.dot(w);
            distance = distance.max(along + q.dot(right).abs() / tan_x).max(along + q.dot(up_img).abs() / tan_y);
        }
        Self {
            eye: center + w * distance,
            target: center,
            up,
            fov_y,
            near: (distance - radius * 1.2).max(distance * 0.01),
            far: distance + radius * 1.5,
        }
    }

    /// Parses `"ex,ey,ez,tx,ty,tz"` (eye and target) with an optional seventh value, the vertical field of
    /// view in degrees. Near and far come from the distance and `scene_radius`.
    pub fn parse(spec: &str, scene_radius: f32) -> Result<Self, String> {
        let values: Result<Vec<f32>, _> = spec.split(',').map(|s| s.trim().parse::<f32>()).collect();
        let values = values.map_err(|e| format!("camera '{spec}': {e} (expected ex,ey,ez,tx,ty,tz[,fov_deg])"))?;
        if values.len() != 6 && values.len() != 7 {
            return Err(format!(
                "camera '{spec}': expected 6 or 7 numbers (ex,ey,ez,tx,ty,tz[,fov_deg]), got {}",
                values.len()
            ));
        }
        if values.iter().any(|v| !v.is_finite()) {
            return Err(format!("camera '{spec}': values must be finite"));
        }
        let eye = Vec3::new(values[0], values[1], values[2]);
        let target = Vec3::new(values[3], values[4], values[5]);
        let distance = (eye - target).length();
        if distance < 1e-6 {
            return Err(format!("camera '{spec}': eye and target coincide"));
        }
        let fov_deg = values.get(6).copied().unwrap_or(40.0);
        if !(1.0..=170.0).contains(&fov_deg) {
            return Err(format!("camera '{spec}': field of view {fov_deg} deg outside 1..170"));
        }
        let dir = (target - eye) / distance;
        let up = if dir.y.abs() > 0.999 { Vec3::Z } else { Vec3::Y };
        let reach = distance + scene_radius.max(distance) * 2.0;
        Ok(Self { eye, target, up, fov_y: fov_deg.to_radians(), near: (distance * 0.01).max(1e-3), far: reach })
    }

    pub fn view(&self) -> Mat4 {
        Mat4::look_at_rh(self.eye, self.target, self.up)
    }

    /// Perspective projection to wgpu's clip space (depth 0 at near, 1 at far).
    pub fn projection(&self, aspect: f32) -> Mat4 {
        Mat4::perspective_rh(self.fov_y, aspect, self.near, self.far)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn framing_puts_every_box_corner_inside_the_image() {
        let (lo, hi) = (Vec3::new(-0.5, 0.0, -0.3), Vec3::new(1.5, 0.8, 0.3));
        for aspect in [0.5f32, 1.0, 16.0 / 9.0, 3.0] {
            let cam = Camera::framing(lo, hi, aspect);
            let vp = cam.projection(aspect) * cam.view();
            for i in 0..8 {
                let c = Vec3::new(
                    if i & 1 == 0 { lo.x } else { hi.x },
                    if i & 2 == 0 { lo.y } else { hi.y },
                    if i & 4 == 0 { lo.z } else { hi.z },
                );
                let clip = vp * c.extend(1.0);
                let ndc = clip.truncate() / clip.w;
                assert!(ndc.x.abs() < 1.0 && ndc.y.abs() < 1.0, "aspect {aspect}: corner {c} at {ndc}");
                assert!(ndc.z > 0.0 && ndc.z < 1.0, "aspect {aspect}: corner {c} depth {}", ndc.z);
            }
        }
    }

    #[test]
    fn framing_looks_over_the_front_wall_of_a_tank() {
        // An open box of walls 0.9 high around a 0.3-high pool: seen from the default elevation the front
        // wall hides the pool; the chosen view looks down into it.
        let s = 0.02;
        let (mut walls, mut water) = (Vec::new(), Vec::new());
        for i in 0..60 {
            for j in 0..45 {
                for k in 0..22 {
                    let p = Vec3::new(-0.6 + i as f32 * s, j as f32 * s, -0.22 + k as f32 * s);
                    let wall = !(2..58).contains(&i) || !(2..20).contains(&k) || j < 2;
                    if wall {
                        walls.push(p);
                    } else if j < 15 {
                        water.push(p);
                    }
                }
            }
        }
        let all: Vec<Vec3> = walls.iter().chain(&water).copied().collect();
        let lo = all.iter().fold(Vec3::MAX, |a, p| a.min(*p));
        let hi = all.iter().fold(Vec3::MIN, |a, p| a.max(*p));
        let aspect = 16.0 / 9.0;
        let plain = Camera::framing(lo, hi, aspect);
        let chosen = Camera::framing_unoccluded(lo, hi, aspect, &water, &walls, s * 0.5);
        let (v_plain, v_chosen) =
            (plain.visible_share(aspect, &water, &walls, s * 0.5), chosen.visible_share(aspect, &water, &walls, s * 0.5));
        assert!(v_plain < 0.1, "the default view should be blocked by the wall ({v_plain})");
        assert!(v_chosen >= Camera::MIN_VISIBLE_SHARE, "chosen view sees {v_chosen}, default {v_plain}");
        assert!(chosen.eye.y > plain.eye.y);
        // Nothing in the way: the default view.
        assert_eq!(Camera::framing_unoccluded(lo, hi, aspect, &water, &[], s * 0.5), plain);
    }

    #[test]
    fn parse_reads_eye_target_and_fov() {
        let cam = Camera::parse("0,1,3, 0,0.5,0, 50", 1.0).unwrap();
        assert_eq!(cam.eye, Vec3::new(0.0, 1.0, 3.0));
        assert_eq!(cam.target, Vec3::new(0.0, 0.5, 0.0));
        assert!((cam.fov_y - 50f32.to_radians()).abs() < 1e-6);
        assert!(cam.near > 0.0 && cam.far > (cam.eye - cam.target).length());
        assert!(Camera::parse("0,1,3,0,0", 1.0).unwrap_err().contains("6 or 7"));
        assert!(Camera::parse("0,1,3,0,1,3", 1.0).unwrap_err().contains("coincide"));
        assert!(Camera::parse("a,1,3,0,1,3", 1.0).is_err());
    }
}
