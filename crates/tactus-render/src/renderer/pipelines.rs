//! The render pipelines and their bind group layouts, built once from the WGSL shaders.

use super::{Instance, MeshVertex, ALBEDO_FORMAT, DEPTH_FORMAT, HDR_FORMAT, LINEAR_DEPTH_FORMAT};

const COMMON_WGSL: &str = include_str!("../shaders/common.wgsl");
const SPLAT_WGSL: &str = include_str!("../shaders/splat.wgsl");
const FILTER_WGSL: &str = include_str!("../shaders/filter.wgsl");
const COMPOSITE_WGSL: &str = include_str!("../shaders/composite.wgsl");
const MESH_WGSL: &str = include_str!("../shaders/mesh.wgsl");

pub(super) struct Pipelines {
    pub(super) opaque: wgpu::RenderPipeline,
    pub(super) surface: wgpu::RenderPipeline,
    pub(super) thickness: wgpu::RenderPipeline,
    pub(super) thickness_blur: wgpu::RenderPipeline,
    pub(super) filter: wgpu::RenderPipeline,
    pub(super) narrow_range: wgpu::RenderPipeline,
    pub(super) deformable_composite: wgpu::RenderPipeline,
    pub(super) fluid_composite: wgpu::RenderPipeline,
    /// The image-sized output into a larger region, nearest pixel.
    pub(super) upscale: wgpu::RenderPipeline,
    pub(super) mesh: wgpu::RenderPipeline,
    pub(super) wall_overlay: wgpu::RenderPipeline,
    pub(super) shadow: wgpu::RenderPipeline,
    pub(super) shadow_layout: wgpu::BindGroupLayout,
    pub(super) splat_layout: wgpu::BindGroupLayout,
    pub(super) thickness_layout: wgpu::BindGroupLayout,
    pub(super) filter_layout: wgpu::BindGroupLayout,
    pub(super) composite_layout: wgpu::BindGroupLayout,
}

impl Pipelines {
    pub(super) fn new(device: &wgpu::Device, output_format: wgpu::TextureFormat) -> Self {
        let module = |label, body: &str| {
            device.create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some(label),
                source: wgpu::ShaderSource::Wgsl(format!("{COMMON_WGSL}\n{body}").into()),
            })
        };
        let splat = module("splat.wgsl", SPLAT_WGSL);
        let filter = module("filter.wgsl", FILTER_WGSL);
        let composite = module("composite.wgsl", COMPOSITE_WGSL);
        let mesh_module = module("mesh.wgsl", MESH_WGSL);

        let uniform = |binding| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Uniform,
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        };
        let tex = |binding| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::FRAGMENT,
            ty: wgpu::BindingType::Texture {
                sample_type: wgpu::TextureSampleType::Float { filterable: false },
                view_dimension: wgpu::TextureViewDimension::D2,
                multisampled: false,
            },
            count: None,
        };
        let layout = |label, entries: &[wgpu::BindGroupLayoutEntry]| {
            device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor { label: Some(label), entries })
        };
        let shadow_map = wgpu::BindGroupLayoutEntry {
            binding: 8,
            visibility: wgpu::ShaderStages::FRAGMENT,
            ty: wgpu::BindingType::Texture {
                sample_type: wgpu::TextureSampleType::Depth,
                view_dimension: wgpu::TextureViewDimension::D2,
                multisampled: false,
            },
            count: None,
        };
        let shadow_compare = wgpu::BindGroupLayoutEntry {
            binding: 9,
            visibility: wgpu::ShaderStages::FRAGMENT,
            ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Comparison),
            count: None,
        };
        let splat_layout = layout("splat", &[uniform(0), shadow_map, shadow_compare]);
        let shadow_layout = layout("shadow pass", &[uniform(0)]);
        let thickness_layout = layout(
            "thickness",
            &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::FRAGMENT,
                ty: wgpu::BindingType::Texture {
                    sample_type: wgpu::TextureSampleType::Depth,
                    view_dimension: wgpu::TextureViewDimension::D2,
                    multisampled: false,
                },
                count: None,
            }],
        );
        let filter_layout = layout("filter", &[uniform(0), uniform(1), tex(2)]);
        let composite_layout =
            layout("composite", &[uniform(0), tex(1), tex(2), tex(3), tex(4), shadow_map, shadow_compare]);
        let pipeline_layout = |groups: &[&wgpu::BindGroupLayout]| {
            let groups: Vec<Option<&wgpu::BindGroupLayout>> = groups.iter().map(|g| Some(*g)).collect();
            device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: None,
                bind_group_layouts: &groups,
                immediate_size: 0,
            })
        };
        let splat_pl = pipeline_layout(&[&splat_layout]);
        let thickness_pl = pipeline_layout(&[&splat_layout, &thickness_layout]);
        let filter_pl = pipeline_layout(&[&filter_layout]);
        let composite_pl = pipeline_layout(&[&composite_layout]);

        let instance_layout = wgpu::VertexBufferLayout {
            array_stride: std::mem::size_of::<Instance>() as u64,
            step_mode: wgpu::VertexStepMode::Instance,
            attributes: &wgpu::vertex_attr_array![0 => Float32x3, 1 => Unorm8x4],
        };
        let depth_state = |write: bool| wgpu::DepthStencilState {
            format: DEPTH_FORMAT,
            depth_write_enabled: Some(write),
            depth_compare: Some(wgpu::CompareFunction::Less),
            stencil: wgpu::StencilState::default(),
            bias: wgpu::DepthBiasState::default(),
        };
        let target = |format, blend: Option<wgpu::BlendState>| {
            Some(wgpu::ColorTargetState { format, blend, write_mask: wgpu::ColorWrites::ALL })
        };
        let splat_pipeline = |label,
                              entry,
                              targets: &[Option<wgpu::ColorTargetState>],
                              depth: Option<wgpu::DepthStencilState>,
                              layout: &wgpu::PipelineLayout| {
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(label),
                layout: Some(layout),
                vertex: wgpu::VertexState {
                    module: &splat,
                    entry_point: Some("vs_splat"),
                    compilation_options: Default::default(),
                    buffers: &[Some(instance_layout.clone())],
                },
                primitive: wgpu::PrimitiveState {
                    topology: wgpu::PrimitiveTopology::TriangleStrip,
                    ..Default::default()
                },
                depth_stencil: depth,
                multisample: wgpu::MultisampleState::default(),
                fragment: Some(wgpu::FragmentState {
                    module: &splat,
                    entry_point: Some(entry),
                    compilation_options: Default::default(),
                    targets,
                }),
                multiview_mask: None,
                cache: None,
            })
        };
        let additive = wgpu::BlendState {
            color: wgpu::BlendComponent {
                src_factor: wgpu::BlendFactor::One,
                dst_factor: wgpu::BlendFactor::One,
                operation: wgpu::BlendOperation::Add,
            },
            alpha: wgpu::BlendComponent {
                src_factor: wgpu::BlendFactor::One,
                dst_factor: wgpu::BlendFactor::One,
                operation: wgpu::BlendOperation::Add,
            },
        };
        let opaque =
            splat_pipeline("opaque spheres", "fs_opaque", &[target(HDR_FORMAT, None)], Some(depth_state(true)), &splat_pl);
        let surface = splat_pipeline(
            "surface depth",
            "fs_surface",
            &[target(LINEAR_DEPTH_FORMAT, None), target(ALBEDO_FORMAT, None)],
            Some(depth_state(true)),
            &splat_pl,
        );
        // Half resolution, occlusion by reading the opaque depth (no depth attachment).
        let thickness =
            splat_pipeline("fluid thickness", "fs_thickness", &[target(HDR_FORMAT, Some(additive))], None, &thickness_pl);

        let mesh_layout = wgpu::VertexBufferLayout {
            array_stride: std::mem::size_of::<MeshVertex>() as u64,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3, 2 => Float32x3, 3 => Unorm8x4],
        };
        let premultiplied_over = wgpu::BlendState {
            color: wgpu::BlendComponent {
                src_factor: wgpu::BlendFactor::One,
                dst_factor: wgpu::BlendFactor::OneMinusSrcAlpha,
                operation: wgpu::BlendOperation::Add,
            },
            alpha: wgpu::BlendComponent {
                src_factor: wgpu::BlendFactor::One,
                dst_factor: wgpu::BlendFactor::OneMinusSrcAlpha,
                operation: wgpu::BlendOperation::Add,
            },
        };
        let mesh_pipeline = |label, entry, blend: Option<wgpu::BlendState>, write_depth: bool| {
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(label),
                layout: Some(&splat_pl),
                vertex: wgpu::VertexState {
                    module: &mesh_module,
                    entry_point: Some("vs_mesh"),
                    compilation_options: Default::default(),
                    buffers: &[Some(mesh_layout.clone())],
                },
                // Both sides: shells are seen from inside through a cut-away, mesh windings vary.
                primitive: wgpu::PrimitiveState { cull_mode: None, ..Default::default() },
                depth_stencil: Some(depth_state(write_depth)),
                multisample: wgpu::MultisampleState::default(),
                fragment: Some(wgpu::FragmentState {
                    module: &mesh_module,
                    entry_point: Some(entry),
                    compilation_options: Default::default(),
                    targets: &[target(HDR_FORMAT, blend)],
                }),
                multiview_mask: None,
                cache: None,
            })
        };
        let mesh = mesh_pipeline("surfaces", "fs_mesh", None, true);
        // The key light's depth of the surfaces, no colour; a slope-scaled bias keeps lit faces from
        // shadowing themselves.
        let shadow_pl = pipeline_layout(&[&shadow_layout]);
        let shadow = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("shadow map"),
            layout: Some(&shadow_pl),
            vertex: wgpu::VertexState {
                module: &mesh_module,
                entry_point: Some("vs_shadow"),
                compilation_options: Default::default(),
                buffers: &[Some(mesh_layout.clone())],
            },
            primitive: wgpu::PrimitiveState { cull_mode: None, ..Default::default() },
            depth_stencil: Some(wgpu::DepthStencilState {
                format: DEPTH_FORMAT,
                depth_write_enabled: Some(true),
                depth_compare: Some(wgpu::CompareFunction::Less),
                stencil: wgpu::StencilState::default(),
                bias: wgpu::DepthBiasState { constant: 4, slope_scale: 2.0, clamp: 0.0 },
            }),
            multisample: wgpu::MultisampleState::default(),
            fragment: None,
            multiview_mask: None,
            cache: None,
        });
        let wall_overlay = mesh_pipeline("translucent walls", "fs_wall_overlay", Some(premultiplied_over), false);

        let fullscreen = |label, layout: &wgpu::PipelineLayout, module: &wgpu::ShaderModule, entry, format| {
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(label),
                layout: Some(layout),
                vertex: wgpu::VertexState {
                    module,
                    entry_point: Some("vs_fullscreen"),
                    compilation_options: Default::default(),
                    buffers: &[],
                },
                primitive: wgpu::PrimitiveState::default(),
                depth_stencil: None,
                multisample: wgpu::MultisampleState::default(),
                fragment: Some(wgpu::FragmentState {
                    module,
                    entry_point: Some(entry),
                    compilation_options: Default::default(),
                    targets: &[target(format, None)],
                }),
                multiview_mask: None,
                cache: None,
            })
        };
        let filter_pipeline = fullscreen("bilateral filter", &filter_pl, &filter, "fs_bilateral", LINEAR_DEPTH_FORMAT);
        let narrow_range = fullscreen("narrow-range filter", &filter_pl, &filter, "fs_narrow_range", LINEAR_DEPTH_FORMAT);
        let thickness_blur = fullscreen("thickness blur", &filter_pl, &filter, "fs_blur_thickness", HDR_FORMAT);
        let deformable_composite =
            fullscreen("deformable composite", &composite_pl, &composite, "fs_deformable", HDR_FORMAT);
        let fluid_composite = fullscreen("fluid composite", &composite_pl, &composite, "fs_fluid", output_format);
        let upscale = fullscreen("upscale", &composite_pl, &composite, "fs_upscale", output_format);

        Self {
            opaque,
            surface,
            thickness,
            thickness_blur,
            filter: filter_pipeline,
            narrow_range,
            deformable_composite,
            fluid_composite,
            upscale,
            mesh,
            wall_overlay,
            shadow,
            shadow_layout,
            splat_layout,
            thickness_layout,
            filter_layout,
            composite_layout,
        }
    }
}
