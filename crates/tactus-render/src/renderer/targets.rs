//! The textures sized to the image and the bind groups that read them (rebuilt on resize).

use super::pipelines::Pipelines;
use super::{Uniforms, ALBEDO_FORMAT, DEPTH_FORMAT, HDR_FORMAT, LINEAR_DEPTH_FORMAT};

/// Textures sized to the image, and the bind groups that read them.
pub(super) struct Targets {
    pub(super) scene_color: wgpu::TextureView,
    pub(super) scene_depth_tex: wgpu::Texture,
    pub(super) scene_depth: wgpu::TextureView,
    pub(super) fluid_depth_tex: wgpu::Texture,
    pub(super) fluid_depth: wgpu::TextureView,
    pub(super) albedo: wgpu::TextureView,
    pub(super) deformable: SmoothChain,
    pub(super) fluid: SmoothChain,
    /// Half resolution.
    pub(super) thickness: wgpu::TextureView,
    pub(super) thickness_bind: wgpu::BindGroup,
    /// Its blur: thickness -> (horizontal) tmp -> (vertical) thickness.
    pub(super) thickness_tmp: wgpu::TextureView,
    pub(super) thickness_blur_h: wgpu::BindGroup,
    pub(super) thickness_blur_v: wgpu::BindGroup,
    pub(super) output_tex: wgpu::Texture,
    pub(super) output: wgpu::TextureView,
    pub(super) deformable_composite: wgpu::BindGroup,
    pub(super) fluid_composite: wgpu::BindGroup,
    /// The output image as the upscale's source.
    pub(super) upscale: wgpu::BindGroup,
    /// Translucent walls, premultiplied colour and coverage.
    pub(super) overlay: wgpu::TextureView,
}

/// Raw front depth -> (horizontal) tmp -> (vertical) smooth, then smooth -> tmp -> smooth per extra
/// iteration.
pub(super) struct SmoothChain {
    pub(super) raw_tex: wgpu::Texture,
    pub(super) raw: wgpu::TextureView,
    pub(super) tmp: wgpu::TextureView,
    pub(super) smooth_tex: wgpu::Texture,
    pub(super) smooth: wgpu::TextureView,
    pub(super) from_raw: wgpu::BindGroup,
    pub(super) from_tmp: wgpu::BindGroup,
    pub(super) from_smooth: wgpu::BindGroup,
}

pub(super) fn texture(
    device: &wgpu::Device,
    label: &str,
    format: wgpu::TextureFormat,
    usage: wgpu::TextureUsages,
    width: u32,
    height: u32,
) -> (wgpu::Texture, wgpu::TextureView) {
    let tex = device.create_texture(&wgpu::TextureDescriptor {
        label: Some(label),
        size: wgpu::Extent3d { width, height, depth_or_array_layers: 1 },
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format,
        usage,
        view_formats: &[],
    });
    let view = tex.create_view(&wgpu::TextureViewDescriptor::default());
    (tex, view)
}

impl Targets {
    pub(super) fn new(
        device: &wgpu::Device,
        pipelines: &Pipelines,
        uniforms: &Uniforms,
        width: u32,
        height: u32,
        output_format: wgpu::TextureFormat,
    ) -> Self {
        use wgpu::TextureUsages as U;
        let Uniforms { globals, filter_h, filter_v, shadow_view, shadow_sampler, .. } = uniforms;
        let sampled = U::RENDER_ATTACHMENT | U::TEXTURE_BINDING;
        let copyable = sampled | U::COPY_SRC | U::COPY_DST;
        let (_, scene_color) = texture(device, "scene colour", HDR_FORMAT, sampled, width, height);
        let (scene_depth_tex, scene_depth) =
            texture(device, "scene depth", DEPTH_FORMAT, U::RENDER_ATTACHMENT | U::COPY_SRC | U::TEXTURE_BINDING, width, height);
        let (fluid_depth_tex, fluid_depth) =
            texture(device, "fluid depth test", DEPTH_FORMAT, U::RENDER_ATTACHMENT | U::COPY_DST, width, height);
        let (_, albedo) = texture(device, "surface albedo", ALBEDO_FORMAT, sampled, width, height);
        let (_, thickness) =
            texture(device, "fluid thickness", HDR_FORMAT, sampled, width.div_ceil(2), height.div_ceil(2));
        let (_, thickness_tmp) =
            texture(device, "fluid thickness blur", HDR_FORMAT, sampled, width.div_ceil(2), height.div_ceil(2));
        let (output_tex, output) = texture(device, "output", output_format, U::RENDER_ATTACHMENT | U::COPY_SRC | U::TEXTURE_BINDING, width, height);
        let (_, overlay) = texture(device, "translucent walls", HDR_FORMAT, sampled, width, height);

        let chain = |name: &str| {
            let (raw_tex, raw) = texture(device, &format!("{name} raw depth"), LINEAR_DEPTH_FORMAT, copyable, width, height);
            let (_, tmp) = texture(device, &format!("{name} filter tmp"), LINEAR_DEPTH_FORMAT, copyable, width, height);
            let (smooth_tex, smooth) =
                texture(device, &format!("{name} smooth depth"), LINEAR_DEPTH_FORMAT, copyable, width, height);
            let bind = |src: &wgpu::TextureView, params: &wgpu::Buffer| {
                device.create_bind_group(&wgpu::BindGroupDescriptor {
                    label: Some("filter"),
                    layout: &pipelines.filter_layout,
                    entries: &[
                        wgpu::BindGroupEntry { binding: 0, resource: globals.as_entire_binding() },
                        wgpu::BindGroupEntry { binding: 1, resource: params.as_entire_binding() },
                        wgpu::BindGroupEntry { binding: 2, resource: wgpu::BindingResource::TextureView(src) },
                    ],
                })
            };
            SmoothChain {
                from_raw: bind(&raw, filter_h),
                from_tmp: bind(&tmp, filter_v),
                from_smooth: bind(&smooth, filter_h),
                raw_tex,
                raw,
                tmp,
                smooth_tex,
                smooth,
            }
        };
        let deformable = chain("deformable");
        let fluid = chain("fluid");
        let composite = |a: &wgpu::TextureView, b: &wgpu::TextureView, c: &wgpu::TextureView, d: &wgpu::TextureView| {
            device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("composite"),
                layout: &pipelines.composite_layout,
                entries: &[
                    wgpu::BindGroupEntry { binding: 0, resource: globals.as_entire_binding() },
                    wgpu::BindGroupEntry { binding: 1, resource: wgpu::BindingResource::TextureView(a) },
                    wgpu::BindGroupEntry { binding: 2, resource: wgpu::BindingResource::TextureView(b) },
                    wgpu::BindGroupEntry { binding: 3, resource: wgpu::BindingResource::TextureView(c) },
                    wgpu::BindGroupEntry { binding: 4, resource: wgpu::BindingResource::TextureView(d) },
                    wgpu::BindGroupEntry { binding: 8, resource: wgpu::BindingResource::TextureView(shadow_view) },
                    wgpu::BindGroupEntry { binding: 9, resource: wgpu::BindingResource::Sampler(shadow_sampler) },
                ],
            })
        };
        let deformable_composite = composite(&deformable.smooth, &albedo, &albedo, &albedo);
        let fluid_composite = composite(&scene_color, &fluid.smooth, &thickness, &overlay);
        let upscale = composite(&output, &fluid.smooth, &thickness, &overlay);
        let blur = |src: &wgpu::TextureView, params: &wgpu::Buffer| {
            device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("thickness blur"),
                layout: &pipelines.filter_layout,
                entries: &[
                    wgpu::BindGroupEntry { binding: 0, resource: globals.as_entire_binding() },
                    wgpu::BindGroupEntry { binding: 1, resource: params.as_entire_binding() },
                    wgpu::BindGroupEntry { binding: 2, resource: wgpu::BindingResource::TextureView(src) },
                ],
            })
        };
        let thickness_blur_h = blur(&thickness, filter_h);
        let thickness_blur_v = blur(&thickness_tmp, filter_v);
        let thickness_bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("thickness"),
            layout: &pipelines.thickness_layout,
            entries: &[wgpu::BindGroupEntry { binding: 0, resource: wgpu::BindingResource::TextureView(&scene_depth) }],
        });
        Self {
            scene_color,
            scene_depth_tex,
            scene_depth,
            fluid_depth_tex,
            fluid_depth,
            albedo,
            deformable,
            fluid,
            thickness,
            thickness_bind,
            thickness_tmp,
            thickness_blur_h,
            thickness_blur_v,
            output_tex,
            output,
            deformable_composite,
            fluid_composite,
            upscale,
            overlay,
        }
    }
}
