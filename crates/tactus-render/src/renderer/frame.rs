//! Each frame's data on the GPU: the particles sorted by kind into instance buffers, the surfaces in
//! world space in one vertex and index buffer, and the uniforms (camera, key light, shadow).

use glam::{Vec3, Vec4};

use super::{check_camera, srgb_to_linear, to_byte, Globals, Instance, MeshVertex, Renderer, Source, SHADOW_SIZE};
use crate::{BodyKind, BodyTable, Camera, DeviceSkin, RenderError, RenderOutput, RenderParticles, SurfaceInstance, WallMode};


impl Renderer {
    /// Validates the input, sorts particles by kind into instance buffers, puts the surfaces in world space
    /// into one vertex and index buffer, and writes the uniforms.
    /// Particles on the device ([`Source::Device`]) are gathered by a compute pass instead
    /// ([`super::device`]); only the torn edges go through the host instance buffers.
    pub(super) fn prepare(&mut self, source: Source, bodies: &BodyTable, camera: &Camera) -> Result<(), RenderError> {
        let no_particles = RenderParticles { positions: &[], body: &[] };
        let (particles, surfaces, edges, skins) = match source {
            Source::Host(f) => (f.particles, f.surfaces, f.edges, &[][..]),
            Source::Device(f) => (no_particles, f.surfaces, f.edges, f.skins),
        };
        let particles = &particles;
        if particles.positions.len() != particles.body.len() {
            return Err(RenderError::InvalidInput(format!(
                "{} positions but {} body indices",
                particles.positions.len(),
                particles.body.len()
            )));
        }
        let radius = bodies.particle_radius;
        if !(radius.is_finite() && radius > 0.0) {
            return Err(RenderError::InvalidInput(format!("particle radius {radius} must be positive")));
        }
        check_camera(camera)?;
        let mut colors = std::mem::take(&mut self.scratch_colors);
        colors.clear();
        colors.extend(bodies.bodies.iter().map(|s| {
            let c = srgb_to_linear(s.color);
            [to_byte(c[0]), to_byte(c[1]), to_byte(c[2]), 255]
        }));
        let surfaced = self.prepare_surfaces(surfaces, skins, bodies, &colors);
        let surfaced = surfaced.and_then(|()| self.sort_particles(particles, &edges, bodies, &colors));
        let surfaced = surfaced.and_then(|()| match source {
            Source::Host(_) => {
                self.device_splats.clear();
                self.device_skins.clear();
                Ok(())
            }
            // (Bodies are marked as surfaced only when surfaces are drawn, not with `show_particles`.)
            Source::Device(f) => {
                self.device_splats.prepare(
                    &self.device,
                    &self.queue,
                    &f.particles,
                    bodies,
                    &colors,
                    &self.scratch_surfaced,
                    &self.scratch_skinned,
                )?;
                let skins = if self.settings.show_particles { &[][..] } else { f.skins };
                self.device_skins.prepare(
                    &self.device,
                    &self.queue,
                    skins,
                    f.particles.positions,
                    f.particles.body.len(),
                    &colors,
                    self.skin_base,
                    &self.mesh_vertices.buffer,
                    &self.mesh_indices.buffer,
                    &self.device_splats.marks,
                )
            }
        });
        self.scratch_colors = colors;
        surfaced?;
        // The shadow box over the host's points: the particles on the host, or only the torn edges when the
        // particles are on the device.
        let light = match source {
            Source::Host(_) => self.light_viewproj(particles),
            Source::Device(_) => self.light_viewproj(&edges),
        };
        self.write_globals(camera, radius, light);
        Ok(())
    }

    /// The surfaces of the frame in world space, with their body colours (alpha 0 marks walls); marks the
    /// bodies that have one. Nothing when the settings ask for particles. After them the rest surfaces of
    /// the skins deformed on the device (`skins`, [`super::skins`]), which its passes overwrite; where
    /// they start is kept in `skin_base`.
    pub(super) fn prepare_surfaces(
        &mut self,
        surfaces: &[SurfaceInstance],
        skins: &[DeviceSkin],
        bodies: &BodyTable,
        colors: &[[u8; 4]],
    ) -> Result<(), RenderError> {
        self.scratch_vertices.clear();
        self.scratch_indices.clear();
        self.scratch_surfaced.clear();
        self.scratch_surfaced.resize(bodies.bodies.len(), false);
        self.scratch_skinned.clear();
        self.scratch_skinned.resize(bodies.bodies.len(), false);
        self.overlay_walls = false;
        if !self.settings.show_particles {
            for (k, s) in surfaces.iter().enumerate() {
                let color = *colors.get(s.body as usize).ok_or_else(|| {
                    RenderError::InvalidInput(format!(
                        "surface {k} belongs to body {}, but the body table has {} entries",
                        s.body,
                        bodies.bodies.len()
                    ))
                })?;
                let m = s.mesh;
                let n = m.positions.len();
                if m.normals.len() != n || m.outward.len() != n {
                    return Err(RenderError::InvalidInput(format!(
                        "surface {k}: {n} positions but {} normals and {} outward directions",
                        m.normals.len(),
                        m.outward.len()
                    )));
                }
                if let Some(bad) = m.indices.iter().find(|&&i| i as usize >= n) {
                    return Err(RenderError::InvalidInput(format!("surface {k}: index {bad} of a mesh of {n} vertices")));
                }
                self.scratch_surfaced[s.body as usize] = true;
                self.overlay_walls |= s.wall;
                let base = self.scratch_vertices.len();
                let color = [color[0], color[1], color[2], if s.wall { 0 } else { 255 }];
                let t = &s.transform;
                let mut finite = true;
                for i in 0..n {
                    let p = t.transform_point3(m.positions[i]);
                    finite &= p.is_finite();
                    self.scratch_vertices.push(MeshVertex {
                        position: p.to_array(),
                        normal: t.transform_vector3(m.normals[i]).to_array(),
                        outward: t.transform_vector3(m.outward[i]).to_array(),
                        color,
                    });
                }
                if !finite {
                    // A body that has gone to infinity is not drawn (its particles are not either).
                    self.scratch_vertices.truncate(base);
                    continue;
                }
                self.scratch_indices.extend(m.indices.iter().map(|&i| i + base as u32));
            }
            self.skin_base = (self.scratch_vertices.len() as u32, self.scratch_indices.len() as u32);
            for (k, s) in skins.iter().enumerate() {
                let color = *colors.get(s.body as usize).ok_or_else(|| {
                    RenderError::InvalidInput(format!(
                        "skin {k} belongs to body {}, but the body table has {} entries",
                        s.body,
                        bodies.bodies.len()
                    ))
                })?;
                self.scratch_surfaced[s.body as usize] = true;
                self.scratch_skinned[s.body as usize] = true;
                let m = s.skin.rest();
                let base = self.scratch_vertices.len() as u32;
                let color = [color[0], color[1], color[2], 255];
                self.scratch_vertices.extend((0..m.positions.len()).map(|i| MeshVertex {
                    position: m.positions[i].to_array(),
                    normal: m.normals[i].to_array(),
                    outward: m.outward[i].to_array(),
                    color,
                }));
                self.scratch_indices.extend(m.indices.iter().map(|&i| i + base));
            }
        }
        self.overlay_walls &= self.settings.walls == WallMode::Translucent;
        self.mesh_vertices.upload(&self.device, &self.queue, &self.scratch_vertices);
        self.mesh_indices.upload(&self.device, &self.queue, &self.scratch_indices);
        Ok(())
    }

    /// Particles by kind into the instance buffers, leaving out those of bodies drawn as surfaces (but for
    /// the torn edges, `edges`).
    pub(super) fn sort_particles(
        &mut self,
        particles: &RenderParticles,
        edges: &RenderParticles,
        bodies: &BodyTable,
        colors: &[[u8; 4]],
    ) -> Result<(), RenderError> {
        for list in &mut self.scratch {
            list.clear();
        }
        if edges.positions.len() != edges.body.len() {
            return Err(RenderError::InvalidInput(format!(
                "{} torn-edge positions but {} body indices",
                edges.positions.len(),
                edges.body.len()
            )));
        }
        let all = particles.positions.iter().zip(particles.body).map(|(p, b)| (p, b, false));
        let torn = edges.positions.iter().zip(edges.body).map(|(p, b)| (p, b, true));
        for (i, (&p, &b, edge)) in all.chain(torn).enumerate() {
            let style = bodies.bodies.get(b as usize).ok_or_else(|| {
                RenderError::InvalidInput(format!(
                    "particle {i} belongs to body {b}, but the body table has {} entries",
                    bodies.bodies.len()
                ))
            })?;
            if !p.is_finite() || (self.scratch_surfaced[b as usize] && !edge) {
                continue;
            }
            let list = match style.kind {
                BodyKind::Opaque => 0,
                BodyKind::Deformable => 1,
                BodyKind::Fluid => 2,
            };
            self.scratch[list].push(Instance { center: p.to_array(), color: colors[b as usize] });
        }
        self.opaque.upload(&self.device, &self.queue, &self.scratch[0]);
        self.deformable.upload(&self.device, &self.queue, &self.scratch[1]);
        self.fluid.upload(&self.device, &self.queue, &self.scratch[2]);
        Ok(())
    }

    /// The key light's view of the scene: an orthographic box along the light direction around every
    /// surface vertex and particle of the frame.
    pub(super) fn light_viewproj(&self, particles: &RenderParticles) -> glam::Mat4 {
        let dir = self.settings.light_dir.normalize_or(Vec3::Y);
        let (mut lo, mut hi) = (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN));
        let points = self.scratch_vertices.iter().map(|v| Vec3::from_array(v.position)).chain(particles.positions.iter().copied());
        for p in points.filter(|p| p.is_finite()) {
            lo = lo.min(p);
            hi = hi.max(p);
        }
        if lo.x > hi.x {
            return glam::Mat4::IDENTITY;
        }
        let centre = (lo + hi) * 0.5;
        let r = ((hi - lo).length() * 0.5).max(1e-3);
        let up = if dir.y.abs() > 0.99 { Vec3::X } else { Vec3::Y };
        let view = glam::Mat4::look_at_rh(centre + dir * (2.0 * r), centre, up);
        glam::Mat4::orthographic_rh(-r, r, -r, r, 0.5 * r, 3.5 * r) * view
    }

    pub(super) fn write_globals(&mut self, camera: &Camera, radius: f32, light_viewproj: glam::Mat4) {
        let s = &self.settings;
        let aspect = self.width as f32 / self.height as f32;
        let view = camera.view();
        let proj = camera.projection(aspect);
        let light_view = view.transform_vector3(s.light_dir.normalize_or(Vec3::Y)).normalize_or(Vec3::Z);
        let drawn = radius * s.splat_scale.max(0.1);
        let absorption_depth = s.absorption_depth.unwrap_or(8.0 * radius).max(1e-6);
        let output = match s.output {
            RenderOutput::Shaded => 0.0,
            RenderOutput::Normals => 1.0,
            RenderOutput::FluidDepth => 2.0,
            RenderOutput::FluidThickness => 3.0,
        };
        let bg = srgb_to_linear(s.background);
        let globals = Globals {
            view: view.to_cols_array_2d(),
            proj: proj.to_cols_array_2d(),
            inv_view: view.inverse().to_cols_array_2d(),
            viewport: [self.width as f32, self.height as f32, 1.0 / self.width as f32, 1.0 / self.height as f32],
            proj_params: [proj.x_axis.x, proj.y_axis.y, camera.near, camera.far],
            light_view: light_view.extend(0.0).to_array(),
            splat: [
                drawn,
                s.filter_radius.max(0.0) * radius,
                s.depth_falloff.max(1e-3) * radius,
                s.max_filter_pixels.max(0.0),
            ],
            // particle volume (2r)^3 over the drawn sphere's volume
            // y: the output format is not sRGB, so the final pass encodes sRGB itself
            splat_extra: [
                8.0 * radius.powi(3) / (4.0 / 3.0 * std::f32::consts::PI * drawn.powi(3)),
                if self.output_format.is_srgb() { 0.0 } else { 1.0 },
                match s.walls {
                    WallMode::Solid => 0.0,
                    WallMode::Translucent => 1.0,
                    WallMode::Hidden => 2.0,
                },
                s.wall_opacity.clamp(0.0, 1.0),
            ],
            fluid: [absorption_depth, s.refraction_pixels * self.height as f32 / 720.0, s.fresnel_f0, output],
            background: Vec4::new(bg[0], bg[1], bg[2], 1.0).to_array(),
            // z: the composite draws the image-sized output, which the upscale copies into the region.
            output_map: [
                self.width as f32 / self.region.0 as f32,
                self.height as f32 / self.region.1 as f32,
                if self.upscaled() { 1.0 } else { 0.0 },
                0.0,
            ],
            light_viewproj: light_viewproj.to_cols_array_2d(),
            shadow: [
                if self.mesh_indices.len > 0 { s.shadow_strength.clamp(0.0, 1.0) } else { 0.0 },
                1.0 / SHADOW_SIZE as f32,
                // thickness blur radius in half-resolution pixels: a drawn particle at the target's distance
                drawn * proj.y_axis.y * 0.25 * self.height as f32 / (camera.target - camera.eye).length().max(1e-6),
                0.0,
            ],
        };
        self.queue.write_buffer(&self.uniforms.globals, 0, bytemuck::bytes_of(&globals));
    }
}
