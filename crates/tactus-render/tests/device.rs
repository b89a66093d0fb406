//! Particles drawn from a position buffer on the renderer's device (`DeviceFrame`): the same image as from
//! host slices, with a non-finite particle left out as on the host, every kind of body, and a position
//! buffer that does not fit is an error.

mod common;

use common::*;
use glam::Vec3;
use tactus_render::wgpu::util::DeviceExt;
use tactus_render::{wgpu, BodyKind, DeviceFrame, DeviceParticles, Frame, RenderError, RenderParticles};

/// Fluid, deformable and opaque particles, and one particle at infinity.
fn scene() -> Scene {
    let mut s = Scene::default();
    block(Vec3::new(-0.2, 0.0, -0.1), Vec3::new(0.0, 0.2, 0.1), 0, 0.15, 3, &mut s);
    block(Vec3::new(0.02, 0.0, -0.06), Vec3::new(0.14, 0.12, 0.06), 1, 0.0, 4, &mut s);
    ball(Vec3::new(0.1, 0.22, 0.05), 0.05, 2, &mut s);
    s.positions.push(Vec3::new(f32::INFINITY, 0.0, 0.0));
    s.body.push(0);
    s
}

fn buffer(device: &wgpu::Device, positions: &[Vec3], usage: wgpu::BufferUsages) -> wgpu::Buffer {
    // (A GPU simulation's layout: vec4 per particle, w unused; here w holds garbage on purpose.)
    let data: Vec<[f32; 4]> = positions.iter().map(|p| [p.x, p.y, p.z, 7.0]).collect();
    device.create_buffer_init(&wgpu::util::BufferInitDescriptor { label: None, contents: bytemuck::cast_slice(&data), usage })
}

#[test]
fn a_frame_from_a_device_buffer_is_the_frame_from_host_slices() {
    let mut r = renderer();
    let s = scene();
    let bodies = table(&[(WATER, BodyKind::Fluid), (RED, BodyKind::Deformable), (GREEN, BodyKind::Opaque)]);
    let cam = front_camera();
    let host = r.render_frame(&Frame::new(s.particles(), &[]), &bodies, &cam).unwrap();
    let buf = buffer(r.device(), &s.positions, wgpu::BufferUsages::STORAGE);
    let no_edges = RenderParticles { positions: &[], body: &[] };
    let frame = DeviceFrame { particles: DeviceParticles { positions: &buf, body: &s.body }, surfaces: &[], edges: no_edges, skins: &[] };
    let device = r.render_device(&frame, &bodies, &cam).unwrap();
    save("device_frame", &device);
    let differ = host.chunks(4).zip(device.chunks(4)).filter(|(a, b)| a != b).count();
    assert_eq!(differ, 0, "{differ} pixels differ between the host and the device frame");
    // Not an empty picture: water, jelly and ball are all there.
    let img = Image { pixels: &device };
    let bg = background_bytes(r.settings.background);
    let drawn = (0..HEIGHT).flat_map(|y| (0..WIDTH).map(move |x| (x, y))).filter(|&(x, y)| !is_background(img.at(x, y), bg)).count();
    assert!(drawn > 3000, "only {drawn} pixels drawn");
    // A host frame after a device frame draws the host particles only (nothing left of the device's): the
    // last 60 particles (part of the ball, the one at infinity).
    let tail = Scene { positions: s.positions[s.positions.len() - 60..].to_vec(), body: s.body[s.body.len() - 60..].to_vec() };
    let a = r.render_frame(&Frame::new(tail.particles(), &[]), &bodies, &cam).unwrap();
    let mut fresh = renderer();
    let b = fresh.render_frame(&Frame::new(tail.particles(), &[]), &bodies, &cam).unwrap();
    assert!(a == b, "a host frame after a device frame differs from one on a fresh renderer");
    // And the device frame again (its entries cached) is the same.
    assert!(r.render_device(&frame, &bodies, &cam).unwrap() == device);
}

#[test]
fn a_device_buffer_that_does_not_fit_is_an_error() {
    let mut r = renderer_sized(32, 24);
    let s = scene();
    let bodies = table(&[(WATER, BodyKind::Fluid), (RED, BodyKind::Deformable), (GREEN, BodyKind::Opaque)]);
    let cam = front_camera();
    let no_edges = RenderParticles { positions: &[], body: &[] };
    let short = buffer(r.device(), &s.positions[..10], wgpu::BufferUsages::STORAGE);
    let frame = DeviceFrame { particles: DeviceParticles { positions: &short, body: &s.body }, surfaces: &[], edges: no_edges, skins: &[] };
    match r.render_device(&frame, &bodies, &cam) {
        Err(RenderError::InvalidInput(m)) => assert!(m.contains("position buffer holds 160 bytes"), "{m}"),
        other => panic!("a short buffer should be refused, got {:?}", other.map(|p| p.len())),
    }
    let vertex = buffer(r.device(), &s.positions, wgpu::BufferUsages::VERTEX);
    let frame = DeviceFrame { particles: DeviceParticles { positions: &vertex, body: &s.body }, surfaces: &[], edges: no_edges, skins: &[] };
    match r.render_device(&frame, &bodies, &cam) {
        Err(RenderError::InvalidInput(m)) => assert!(m.contains("STORAGE"), "{m}"),
        other => panic!("a buffer without STORAGE should be refused, got {:?}", other.map(|p| p.len())),
    }
    let full = buffer(r.device(), &s.positions, wgpu::BufferUsages::STORAGE);
    let mut bad = s.body.clone();
    bad[5] = 9;
    let frame = DeviceFrame { particles: DeviceParticles { positions: &full, body: &bad }, surfaces: &[], edges: no_edges, skins: &[] };
    match r.render_device(&frame, &bodies, &cam) {
        Err(RenderError::InvalidInput(m)) => assert!(m.contains("particle 5 belongs to body 9"), "{m}"),
        other => panic!("a bad body index should be refused, got {:?}", other.map(|p| p.len())),
    }
}
