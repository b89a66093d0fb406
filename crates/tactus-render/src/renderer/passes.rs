//! The passes of one frame, in the order of the module's list ([`super`]): shadow map, opaque,
//! deformable surface, smoothing and composite, translucent walls, fluid front depth, thickness,
//! smoothing and composite.

use super::targets::SmoothChain;
use super::{srgb_to_linear, InstanceBuffer, Renderer};
use crate::SurfaceFilter;

impl Renderer {
    pub(super) fn encode_passes(&self, encoder: &mut wgpu::CommandEncoder, output: &wgpu::TextureView) {
        // Skinned surfaces on the device into the surface buffers, before the shadow and opaque passes,
        // and their torn edges marked for the gather.
        self.device_skins.encode(encoder);
        // Particles on the device into the instance layout, before any pass draws them.
        self.device_splats.encode(encoder);
        let t = &self.targets;
        let p = &self.pipelines;
        let bg = srgb_to_linear(self.settings.background);
        let clear_zero = wgpu::Operations { load: wgpu::LoadOp::Clear(wgpu::Color::TRANSPARENT), store: wgpu::StoreOp::Store };
        let load = wgpu::Operations { load: wgpu::LoadOp::<wgpu::Color>::Load, store: wgpu::StoreOp::Store };
        let load_depth = wgpu::Operations { load: wgpu::LoadOp::<f32>::Load, store: wgpu::StoreOp::Store };
        let color = |view, ops| Some(wgpu::RenderPassColorAttachment { view, depth_slice: None, resolve_target: None, ops });
        let depth = |view, ops| {
            Some(wgpu::RenderPassDepthStencilAttachment { view, depth_ops: Some(ops), stencil_ops: None })
        };

        // 0. The key light's shadow map of the surfaces (not read without them: shadow strength 0).
        if self.mesh_indices.len > 0 {
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("shadow map"),
                color_attachments: &[],
                depth_stencil_attachment: depth(
                    &self.uniforms.shadow_view,
                    wgpu::Operations { load: wgpu::LoadOp::Clear(1.0), store: wgpu::StoreOp::Store },
                ),
                ..Default::default()
            });
            pass.set_pipeline(&p.shadow);
            pass.set_bind_group(0, &self.uniforms.shadow_bind, &[]);
            pass.set_vertex_buffer(0, self.mesh_vertices.buffer.slice(..));
            pass.set_index_buffer(self.mesh_indices.buffer.slice(..), wgpu::IndexFormat::Uint32);
            pass.draw_indexed(0..self.mesh_indices.len, 0, 0..1);
        }

        // 1. Opaque spheres.
        {
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("opaque"),
                color_attachments: &[color(
                    &t.scene_color,
                    wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color {
                            r: bg[0] as f64,
                            g: bg[1] as f64,
                            b: bg[2] as f64,
                            a: 1.0,
                        }),
                        store: wgpu::StoreOp::Store,
                    },
                )],
                depth_stencil_attachment: depth(
                    &t.scene_depth,
                    wgpu::Operations { load: wgpu::LoadOp::Clear(1.0), store: wgpu::StoreOp::Store },
                ),
                ..Default::default()
            });
            self.draw_splats(&mut pass, &p.opaque, 0);
            self.draw_surfaces(&mut pass, &p.mesh);
        }

        // 2-3. Deformable: front depth against the opaque depth, smoothing, opaque shading.
        if self.splat_count(1) > 0 {
            {
                let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                    label: Some("deformable surface"),
                    color_attachments: &[color(&t.deformable.raw, clear_zero), color(&t.albedo, clear_zero)],
                    depth_stencil_attachment: depth(&t.scene_depth, load_depth),
                    ..Default::default()
                });
                self.draw_splats(&mut pass, &p.surface, 1);
            }
            self.smooth(encoder, &t.deformable);
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("deformable composite"),
                color_attachments: &[color(&t.scene_color, load)],
                ..Default::default()
            });
            pass.set_pipeline(&p.deformable_composite);
            pass.set_bind_group(0, &t.deformable_composite, &[]);
            pass.draw(0..3, 0..1);
        }

        // Translucent walls, over what they hide (blended in the composite); cleared when there are none.
        {
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("translucent walls"),
                color_attachments: &[color(&t.overlay, clear_zero)],
                depth_stencil_attachment: if self.overlay_walls { depth(&t.scene_depth, load_depth) } else { None },
                ..Default::default()
            });
            if self.overlay_walls {
                self.draw_surfaces(&mut pass, &p.wall_overlay);
            }
        }

        // 4. Fluid front depth, tested against a copy of the opaque (and deformable) depth.
        if self.splat_count(2) > 0 {
            let size = wgpu::Extent3d { width: self.width, height: self.height, depth_or_array_layers: 1 };
            encoder.copy_texture_to_texture(whole(&t.scene_depth_tex), whole(&t.fluid_depth_tex), size);
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("fluid front depth"),
                // The albedo image is free again after the deformable composite: scratch for the colour
                // output of the surface shader.
                color_attachments: &[color(&t.fluid.raw, clear_zero), color(&t.albedo, clear_zero)],
                depth_stencil_attachment: depth(&t.fluid_depth, load_depth),
                ..Default::default()
            });
            self.draw_splats(&mut pass, &p.surface, 2);
        } else {
            // No fluid: the composite must find no fluid surface (not last frame's).
            let _clear = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("no fluid"),
                color_attachments: &[color(&t.fluid.smooth, clear_zero)],
                ..Default::default()
            });
        }
        if self.splat_count(2) > 0 {
            // 5. Thickness.
            {
                let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                    label: Some("fluid thickness"),
                    color_attachments: &[color(&t.thickness, clear_zero)],
                    ..Default::default()
                });
                pass.set_bind_group(1, &t.thickness_bind, &[]);
                self.draw_splats(&mut pass, &p.thickness, 2);
            }
            // 5b. Thickness blurred over about a particle, so single particles' chords do not show as discs.
            for (source, target) in [(&t.thickness_blur_h, &t.thickness_tmp), (&t.thickness_blur_v, &t.thickness)] {
                let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                    label: Some("thickness blur"),
                    color_attachments: &[color(target, clear_zero)],
                    ..Default::default()
                });
                pass.set_pipeline(&p.thickness_blur);
                pass.set_bind_group(0, source, &[]);
                pass.draw(0..3, 0..1);
            }
            // 6. Smoothing.
            self.smooth(encoder, &t.fluid);
        }

        // 7. Composite into the output; into a region larger than the image (a render scale below 1),
        // at the image's resolution first, then copied up (the same pixels, at a fetch a pixel instead of
        // the composite's work: at scale 0.25 in a 960 x 600 window on lavapipe, 40% of a frame).
        let upscaled = self.upscaled();
        {
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("fluid composite"),
                color_attachments: &[color(if upscaled { &t.output } else { output }, clear_zero)],
                ..Default::default()
            });
            if !upscaled {
                pass.set_viewport(0.0, 0.0, self.region.0 as f32, self.region.1 as f32, 0.0, 1.0);
            }
            pass.set_pipeline(&p.fluid_composite);
            pass.set_bind_group(0, &t.fluid_composite, &[]);
            pass.draw(0..3, 0..1);
        }
        if upscaled {
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("upscale"),
                color_attachments: &[color(output, clear_zero)],
                ..Default::default()
            });
            pass.set_viewport(0.0, 0.0, self.region.0 as f32, self.region.1 as f32, 0.0, 1.0);
            pass.set_pipeline(&p.upscale);
            pass.set_bind_group(0, &t.upscale, &[]);
            pass.draw(0..3, 0..1);
        }
    }

    /// Whether the frame is drawn into a region larger than the image (composited, then copied up).
    pub(super) fn upscaled(&self) -> bool {
        self.region.0 > self.width || self.region.1 > self.height
    }

    pub(super) fn draw_surfaces(&self, pass: &mut wgpu::RenderPass<'_>, pipeline: &wgpu::RenderPipeline) {
        if self.mesh_indices.len == 0 {
            return;
        }
        pass.set_pipeline(pipeline);
        pass.set_bind_group(0, &self.splat_bind, &[]);
        pass.set_vertex_buffer(0, self.mesh_vertices.buffer.slice(..));
        pass.set_index_buffer(self.mesh_indices.buffer.slice(..), wgpu::IndexFormat::Uint32);
        pass.draw_indexed(0..self.mesh_indices.len, 0, 0..1);
    }

    /// The host instances of `kind` (0 opaque, 1 deformable, 2 fluid).
    fn host_splats(&self, kind: usize) -> &InstanceBuffer {
        [&self.opaque, &self.deformable, &self.fluid][kind]
    }

    /// Splats of `kind` this frame: gathered on the device and from the host.
    pub(super) fn splat_count(&self, kind: usize) -> u32 {
        self.device_splats.ranges[kind].len() as u32 + self.host_splats(kind).len
    }

    /// The splats of `kind`: those gathered on the device (particles of a [`crate::DeviceFrame`]), then the
    /// host's (particles of a [`crate::Frame`], or the torn edges of a device frame).
    pub(super) fn draw_splats(&self, pass: &mut wgpu::RenderPass<'_>, pipeline: &wgpu::RenderPipeline, kind: usize) {
        if self.splat_count(kind) == 0 {
            return;
        }
        pass.set_pipeline(pipeline);
        pass.set_bind_group(0, &self.splat_bind, &[]);
        let device = self.device_splats.ranges[kind].clone();
        if !device.is_empty() {
            pass.set_vertex_buffer(0, self.device_splats.instances.buffer.slice(..));
            pass.draw(0..4, device);
        }
        let host = self.host_splats(kind);
        if host.len > 0 {
            pass.set_vertex_buffer(0, host.buffer.slice(..));
            pass.draw(0..4, 0..host.len);
        }
    }

    /// The surface filter: `settings.filter_iterations` times a horizontal and a vertical pass, raw -> smooth.
    pub(super) fn smooth(&self, encoder: &mut wgpu::CommandEncoder, chain: &SmoothChain) {
        let iterations = self.settings.filter_iterations;
        if iterations == 0 {
            encoder.copy_texture_to_texture(
                whole(&chain.raw_tex),
                whole(&chain.smooth_tex),
                wgpu::Extent3d { width: self.width, height: self.height, depth_or_array_layers: 1 },
            );
            return;
        }
        // Both filters are separable: per iteration a horizontal pass (raw or smooth -> tmp) and a vertical
        // one (tmp -> smooth).
        let pipeline = match self.settings.filter {
            SurfaceFilter::NarrowRange => &self.pipelines.narrow_range,
            SurfaceFilter::Bilateral => &self.pipelines.filter,
        };
        for i in 0..iterations {
            let first = if i == 0 { &chain.from_raw } else { &chain.from_smooth };
            self.filter_pass(encoder, pipeline, first, &chain.tmp);
            self.filter_pass(encoder, pipeline, &chain.from_tmp, &chain.smooth);
        }
    }

    pub(super) fn filter_pass(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        pipeline: &wgpu::RenderPipeline,
        source: &wgpu::BindGroup,
        target: &wgpu::TextureView,
    ) {
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("depth filter"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: target,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations { load: wgpu::LoadOp::Clear(wgpu::Color::TRANSPARENT), store: wgpu::StoreOp::Store },
            })],
            ..Default::default()
        });
        pass.set_pipeline(pipeline);
        pass.set_bind_group(0, source, &[]);
        pass.draw(0..3, 0..1);
    }
}

fn whole(texture: &wgpu::Texture) -> wgpu::TexelCopyTextureInfo<'_> {
    wgpu::TexelCopyTextureInfo { texture, mip_level: 0, origin: wgpu::Origin3d::ZERO, aspect: wgpu::TextureAspect::All }
}
