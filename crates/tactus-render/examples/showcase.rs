//! Renders a small synthetic multistate scene (floor, wavy fluid pool, rigid ball, deformable cube) with
//! the default framing camera and writes it as a PNG.
//!
//! `cargo run -p tactus-render --example showcase -- OUT.png [WIDTHxHEIGHT] [shaded|normals|depth|thickness]`

use glam::Vec3;
use tactus_render::{BodyKind, BodyStyle, BodyTable, Camera, RenderOutput, RenderParticles, Renderer};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let out = args.get(1).map(String::as_str).unwrap_or("showcase.png");
    let (w, h) = match args.get(2) {
        Some(s) => {
            let (a, b) = s.split_once('x').ok_or("size must be WIDTHxHEIGHT")?;
            (a.parse()?, b.parse()?)
        }
        None => (640, 360),
    };
    let output = match args.get(3).map(String::as_str) {
        None | Some("shaded") => RenderOutput::Shaded,
        Some("normals") => RenderOutput::Normals,
        Some("depth") => RenderOutput::FluidDepth,
        Some("thickness") => RenderOutput::FluidThickness,
        Some(other) => return Err(format!("unknown output '{other}'").into()),
    };
    let s = 0.02f32;
    let mut positions = Vec::new();
    let mut body = Vec::new();
    let mut push = |p: Vec3, b: u32| {
        positions.push(p);
        body.push(b);
    };
    // Floor (static), 1.2 x 0.8 m, two layers.
    for i in 0..60 {
        for k in 0..40 {
            for j in 0..2 {
                push(Vec3::new(-0.6 + (i as f32 + 0.5) * s, -(j as f32 + 0.5) * s, -0.4 + (k as f32 + 0.5) * s), 0);
            }
        }
    }
    // Fluid pool with a wavy top.
    for i in 0..35 {
        for k in 0..36 {
            let (x, z) = (-0.58 + (i as f32 + 0.5) * s, -0.36 + (k as f32 + 0.5) * s);
            // Columns stretched to a continuous height, as a settled fluid is never on the lattice.
            let top = 0.16 + 0.03 * (x * 18.0).sin() * (z * 11.0).cos();
            let n = ((top - 0.5 * s) / s).round().max(1.0) as usize;
            for j in 0..n {
                push(Vec3::new(x, 0.5 * s + (top - s) * j as f32 / (n - 1).max(1) as f32, z), 1);
            }
        }
    }
    // Rigid ball, half in the fluid.
    let c = Vec3::new(-0.2, 0.16, 0.05);
    for i in -4..=4 {
        for j in -4..=4 {
            for k in -4..=4 {
                let d = Vec3::new(i as f32, j as f32, k as f32) * s;
                if d.length() <= 0.08 {
                    push(c + d, 2);
                }
            }
        }
    }
    // Deformable cube on the floor.
    for i in 0..10 {
        for j in 0..10 {
            for k in 0..10 {
                push(Vec3::new(0.25, 0.0, -0.1) + (Vec3::new(i as f32, j as f32, k as f32) + 0.5) * s, 3);
            }
        }
    }
    let bodies = BodyTable {
        bodies: vec![
            BodyStyle { color: [0.55, 0.52, 0.48], kind: BodyKind::Opaque },
            BodyStyle { color: [0.25, 0.55, 0.9], kind: BodyKind::Fluid },
            BodyStyle { color: [0.9, 0.15, 0.1], kind: BodyKind::Opaque },
            BodyStyle { color: [0.3, 0.8, 0.35], kind: BodyKind::Deformable },
        ],
        particle_radius: s * 0.5,
    };
    let (lo, hi) = positions.iter().fold((Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
    let camera = Camera::framing(lo, hi, w as f32 / h as f32);
    let mut renderer = Renderer::new_headless(w, h)?;
    renderer.settings.output = output;
    let t = std::time::Instant::now();
    let pixels = renderer.render(&RenderParticles { positions: &positions, body: &body }, &bodies, &camera)?;
    eprintln!(
        "{} particles, {w}x{h}, {:.1} ms on {} ({})",
        positions.len(),
        t.elapsed().as_secs_f64() * 1e3,
        renderer.info().adapter_name,
        renderer.info().backend
    );
    image::save_buffer(out, &pixels, w, h, image::ColorType::Rgba8)?;
    Ok(())
}
