//! Skinned surfaces deformed on the device (`DeviceSkin`): the frame equals the frame of the same surface
//! skinned on the host (`Skin::deform`) within 2/255 per channel, for a squashed and turned body (the
//! corotations applied) and for a torn one (the triangles the host drops are not drawn, the particles
//! along the tear are drawn as its edge), with the skinned body's particles after another body's in the
//! buffers.

mod common;

use common::*;
use glam::{Affine3A, Quat, Vec3};
use tactus_render::wgpu::util::DeviceExt;
use tactus_render::{
    wgpu, BodyKind, DeviceFrame, DeviceParticles, DeviceSkin, Frame, RenderParticles, Shell, Skin, SurfaceInstance,
    SurfaceMesh, Tessellation,
};

fn buffer(device: &wgpu::Device, data: &[[f32; 4]]) -> wgpu::Buffer {
    device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: None,
        contents: bytemuck::cast_slice(data),
        usage: wgpu::BufferUsages::STORAGE,
    })
}

/// Largest per-channel difference of two RGBA8 images, and how many pixels differ at all.
fn difference(a: &[u8], b: &[u8]) -> (u8, usize) {
    let max = a.iter().zip(b).map(|(x, y)| x.abs_diff(*y)).max().unwrap_or(0);
    (max, a.chunks(4).zip(b.chunks(4)).filter(|(x, y)| x != y).count())
}

#[test]
fn a_surface_skinned_on_the_device_is_the_surface_skinned_on_the_host() {
    let mut r = renderer();
    r.settings.show_particles = false;
    let bodies = table(&[(RED, BodyKind::Deformable), (GREEN, BodyKind::Opaque), (WATER, BodyKind::Opaque)]);
    let cam = front_camera();
    // A green block drawn as particles (indices 0..m), then the red jelly (m..): the skin's particle j is
    // element m + j of the buffers.
    let mut s = Scene::default();
    block(Vec3::new(0.12, 0.0, -0.06), Vec3::new(0.24, 0.12, 0.06), 1, 0.0, 2, &mut s);
    let m = s.positions.len();
    let (lo, hi) = (Vec3::new(-0.16, 0.06, -0.06), Vec3::new(0.08, 0.22, 0.06));
    let mut jelly = Scene::default();
    block(lo, hi, 0, 0.0, 1, &mut jelly);
    let mesh = SurfaceMesh::cuboid((hi - lo) * 0.5, None, &Tessellation { segments: 32, max_edge: SPACING })
        .transformed(&Affine3A::from_translation((hi + lo) * 0.5));
    let mut skin = Skin::bind(mesh, &jelly.positions, 2.0 * SPACING, 2.0 * SPACING);
    // A tank around everything (the same shadow box on both paths: the host's would also span the
    // particles and the deformed jelly, the device's the jelly at rest).
    let tess = Tessellation { segments: 48, max_edge: f32::INFINITY };
    let tank = SurfaceMesh::cuboid(Vec3::new(0.4, 0.25, 0.2), Some(Shell { thickness: 0.02, open_top: true }), &tess)
        .transformed(&Affine3A::from_translation(Vec3::new(0.0, 0.1, 0.0)));
    let walls = SurfaceInstance { body: 2, mesh: &tank, transform: Affine3A::IDENTITY, wall: true };

    let squash = |p: Vec3| Vec3::new(p.x * 1.1, 0.15 + (p.y - 0.15) * 0.8, p.z * 1.1);
    let turn = Quat::from_rotation_y(25f32.to_radians()) * Quat::from_rotation_x(10f32.to_radians());
    let centre = Vec3::new(-0.04, 0.14, 0.0);
    let cases: [(&str, Box<dyn Fn(Vec3) -> Vec3>, Quat); 3] = [
        ("rest", Box::new(|p| p), Quat::IDENTITY),
        ("squashed_turned", Box::new(move |p| centre + turn * (squash(p) - centre)), turn),
        // the halves left and right of x = -0.04 pulled 0.1 m apart
        ("torn", Box::new(|p: Vec3| p + Vec3::X * if p.x > -0.04 { 0.05 } else { -0.05 }), Quat::IDENTITY),
    ];
    let mut device_frames = Vec::new();
    for (name, motion, rotation) in cases {
        let moved: Vec<Vec3> = jelly.positions.iter().map(|&p| motion(p)).collect();
        let rotations = vec![rotation; moved.len()];
        skin.deform(&moved, &rotations, &jelly.positions);
        let mut all = s.clone();
        all.positions.extend_from_slice(&moved);
        all.body.extend_from_slice(&jelly.body);
        // Host: the surface skinned by Skin::deform, with its torn edges.
        let surfaces = [walls, SurfaceInstance { body: 0, mesh: skin.mesh(), transform: Affine3A::IDENTITY, wall: false }];
        let no_edges = RenderParticles { positions: &[], body: &[] };
        let edge_positions: Vec<Vec3> = skin.torn_particles().iter().map(|&j| moved[j as usize]).collect();
        let edge_body = vec![0; edge_positions.len()];
        let edges = RenderParticles { positions: &edge_positions, body: &edge_body };
        let host = r.render_frame(&Frame { particles: all.particles(), surfaces: &surfaces, edges }, &bodies, &cam).unwrap();
        // Device: the particles and their corotations in buffers.
        let pos: Vec<[f32; 4]> = all.positions.iter().map(|p| [p.x, p.y, p.z, 1.0]).collect();
        let mut rot = vec![[0.0, 0.0, 0.0, 1.0]; m];
        rot.extend(rotations.iter().map(|q| q.to_array()));
        let (pos, rot) = (buffer(r.device(), &pos), buffer(r.device(), &rot));
        let skins = [DeviceSkin { body: 0, skin: &skin, first: m as u32, rotations: &rot }];
        let frame = DeviceFrame {
            particles: DeviceParticles { positions: &pos, body: &all.body },
            surfaces: &surfaces[..1],
            edges: no_edges,
            skins: &skins,
        };
        let device = r.render_device(&frame, &bodies, &cam).unwrap();
        save(&format!("device_skin_{name}"), &device);
        let (max, pixels) = difference(&host, &device);
        println!("{name}: {} triangles torn on the host; device and host frames differ by at most {max}/255 in {pixels} pixels", skin.torn_triangles());
        assert!(max <= 2, "{name}: the device-skinned frame differs from the host-skinned one by {max}/255 ({pixels} pixels)");
        if name == "torn" {
            assert!(skin.torn_triangles() > 20, "the pulled-apart jelly should tear, {} triangles do", skin.torn_triangles());
            // The torn triangles matter to the picture: kept, they would cover the gap.
            let mut whole = skin.mesh().clone();
            whole.indices = skin.rest().indices.clone();
            let surfaces = [walls, SurfaceInstance { body: 0, mesh: &whole, transform: Affine3A::IDENTITY, wall: false }];
            let kept = r.render_frame(&Frame { particles: all.particles(), surfaces: &surfaces, edges: no_edges }, &bodies, &cam).unwrap();
            let (_, gap) = difference(&kept, &device);
            assert!(gap > 300, "the torn triangles cover only {gap} pixels");
            // And the edge is drawn: without it the frame differs.
            let surfaces = [walls, SurfaceInstance { body: 0, mesh: skin.mesh(), transform: Affine3A::IDENTITY, wall: false }];
            let bare = r.render_frame(&Frame { particles: all.particles(), surfaces: &surfaces, edges: no_edges }, &bodies, &cam).unwrap();
            let (_, edge) = difference(&bare, &device);
            println!("torn: {} edge particles, {edge} pixels of them", edge_positions.len());
            assert!(edge > 50, "the torn edge's particles change only {edge} pixels");
        } else {
            assert_eq!(skin.torn_triangles(), 0, "{name}");
        }
        device_frames.push(device);
    }
    // The device frames follow the particles: the deformed jelly is not the jelly at rest.
    let (_, moved) = difference(&device_frames[0], &device_frames[1]);
    assert!(moved > 1000, "the squashed, turned jelly changes only {moved} pixels");
}

#[test]
fn a_skin_whose_particles_the_buffers_do_not_hold_is_an_error() {
    let mut r = renderer_sized(32, 24);
    r.settings.show_particles = false;
    let bodies = table(&[(RED, BodyKind::Deformable)]);
    let mut jelly = Scene::default();
    block(Vec3::new(-0.04, 0.0, -0.04), Vec3::new(0.04, 0.08, 0.04), 0, 0.0, 1, &mut jelly);
    let mesh = SurfaceMesh::cuboid(Vec3::splat(0.04), None, &Tessellation { segments: 16, max_edge: SPACING })
        .transformed(&Affine3A::from_translation(Vec3::new(0.0, 0.04, 0.0)));
    let skin = Skin::bind(mesh, &jelly.positions, 2.0 * SPACING, 2.0 * SPACING);
    let n = jelly.positions.len();
    let pos: Vec<[f32; 4]> = jelly.positions.iter().map(|p| [p.x, p.y, p.z, 1.0]).collect();
    let pos = buffer(r.device(), &pos);
    let short = buffer(r.device(), &vec![[0.0, 0.0, 0.0, 1.0]; n - 1]);
    let skins = [DeviceSkin { body: 0, skin: &skin, first: 0, rotations: &short }];
    let no_edges = RenderParticles { positions: &[], body: &[] };
    let frame = DeviceFrame { particles: DeviceParticles { positions: &pos, body: &jelly.body }, surfaces: &[], edges: no_edges, skins: &skins };
    match r.render_device(&frame, &bodies, &front_camera()) {
        Err(tactus_render::RenderError::InvalidInput(m)) => assert!(m.contains("rotation buffer holds"), "{m}"),
        other => panic!("a short rotation buffer should be refused, got {:?}", other.map(|p| p.len())),
    }
    // The skin's particles start past the frame's.
    let rot = buffer(r.device(), &vec![[0.0, 0.0, 0.0, 1.0]; 2 * n]);
    let skins = [DeviceSkin { body: 0, skin: &skin, first: 1, rotations: &rot }];
    let frame = DeviceFrame { skins: &skins, ..frame };
    match r.render_device(&frame, &bodies, &front_camera()) {
        Err(tactus_render::RenderError::InvalidInput(m)) => assert!(m.contains(&format!("the frame has {n} particles")), "{m}"),
        other => panic!("a skin past the frame's particles should be refused, got {:?}", other.map(|p| p.len())),
    }
}
