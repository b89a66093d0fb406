//! The renderer on a caller's device and output format (as a window surface needs), checked against the
//! headless RGBA frames.

mod common;

use common::*;
use glam::Vec3;
use tactus_render::wgpu;
use tactus_render::{BodyKind, Renderer};

fn device() -> (wgpu::Adapter, wgpu::Device, wgpu::Queue) {
    let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
    let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions::default()))
        .unwrap_or_else(|e| panic!("no GPU adapter ({e}): apt-get install -y mesa-vulkan-drivers"));
    let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor::default())).unwrap();
    (adapter, device, queue)
}

fn scene() -> (Scene, tactus_render::BodyTable) {
    let mut s = Scene::default();
    block(Vec3::new(-0.2, 0.0, -0.1), Vec3::new(0.2, 0.3, 0.1), 0, 0.15, 5, &mut s);
    ball(Vec3::new(0.1, 0.15, 0.2), 0.05, 1, &mut s);
    block(Vec3::new(-0.3, 0.0, -0.3), Vec3::new(-0.1, 0.1, -0.15), 2, 0.0, 1, &mut s);
    (s, table(&[(WATER, BodyKind::Fluid), (RED, BodyKind::Opaque), (GREEN, BodyKind::Deformable)]))
}

#[test]
fn bgra_outputs_match_the_headless_rgba_frame() {
    let (s, bodies) = scene();
    let cam = front_camera();
    let reference = renderer().render(&s.particles(), &bodies, &cam).unwrap();
    save("targets_reference", &reference);
    for (format, tolerance) in [(wgpu::TextureFormat::Bgra8UnormSrgb, 0), (wgpu::TextureFormat::Bgra8Unorm, 2)] {
        let (adapter, device, queue) = device();
        let mut r = Renderer::from_device(&adapter, device, queue, WIDTH, HEIGHT, format).unwrap();
        assert_eq!(r.output_format(), format);
        let got = r.render(&s.particles(), &bodies, &cam).unwrap();
        let worst = got.iter().zip(&reference).map(|(a, b)| (*a as i32 - *b as i32).abs()).max().unwrap();
        assert!(worst <= tolerance, "{format:?}: differs from the RGBA frame by up to {worst}");
    }
}

#[test]
fn render_into_draws_into_the_callers_texture() {
    let (s, bodies) = scene();
    let cam = front_camera();
    let (adapter, device, queue) = device();
    let format = wgpu::TextureFormat::Rgba8UnormSrgb;
    let mut r = Renderer::from_device(&adapter, device.clone(), queue.clone(), WIDTH, HEIGHT, format).unwrap();
    let reference = r.render(&s.particles(), &bodies, &cam).unwrap();
    let target = device.create_texture(&wgpu::TextureDescriptor {
        label: Some("caller target"),
        size: wgpu::Extent3d { width: WIDTH, height: HEIGHT, depth_or_array_layers: 1 },
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format,
        usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
        view_formats: &[],
    });
    let view = target.create_view(&Default::default());
    r.render_into(&view, &s.particles(), &bodies, &cam).unwrap();
    // Read the caller's texture back by hand.
    let row = WIDTH * 4; // 1024: a multiple of 256
    let buffer = device.create_buffer(&wgpu::BufferDescriptor {
        label: None,
        size: (row * HEIGHT) as u64,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let mut encoder = device.create_command_encoder(&Default::default());
    encoder.copy_texture_to_buffer(
        target.as_image_copy(),
        wgpu::TexelCopyBufferInfo {
            buffer: &buffer,
            layout: wgpu::TexelCopyBufferLayout { offset: 0, bytes_per_row: Some(row), rows_per_image: None },
        },
        wgpu::Extent3d { width: WIDTH, height: HEIGHT, depth_or_array_layers: 1 },
    );
    queue.submit([encoder.finish()]);
    buffer.map_async(wgpu::MapMode::Read, .., |r| r.unwrap());
    device.poll(wgpu::PollType::Wait { submission_index: None, timeout: None }).unwrap();
    let got = buffer.get_mapped_range(..).unwrap().to_vec();
    assert!(got == reference, "render_into and render disagree");
    // A wrong-format target is an error, not a crash.
    assert!(Renderer::from_device(&adapter, device, queue, 8, 8, wgpu::TextureFormat::Rgba16Float).is_err());
}
