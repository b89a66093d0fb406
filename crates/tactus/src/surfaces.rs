//! The surfaces bodies are drawn with: each rigid, static and deformable body's shape tessellated (or its
//! mesh file's triangles), placed where the scene put it, and moved with the simulation each frame: static
//! ones stay, rigid ones follow their pose, deformable ones are skinned to their particles with the
//! corotations of the elastic solver ([`tactus_render::Skin`]). Fluids have no surface here: the renderer
//! makes theirs in screen space. Static bodies with a shell (tanks, cups) are container walls, which the
//! renderer cuts away where they face the camera.

use glam::{Affine3A, Quat, Vec3};
use tactus_core::{MatterState, Model, SceneDesc, Shape, State};
use tactus_render::{DeviceSkin, RenderParticles, Shell, Skin, SurfaceInstance, SurfaceMesh, Tessellation};

/// Edges sharper than this keep separate normals on a mesh file's surface.
const CREASE_DEGREES: f32 = 40.0;

/// The surfaces of a scene's bodies and how each follows the simulation.
pub struct BodySurfaces {
    items: Vec<BodySurface>,
    /// The particles along the tears of skinned bodies at the last update, and their bodies.
    edge_positions: Vec<Vec3>,
    edge_body: Vec<u32>,
}

struct BodySurface {
    body: u32,
    wall: bool,
    motion: Motion,
}

enum Motion {
    /// Static: the surface in world space.
    Fixed(SurfaceMesh),
    /// Rigid: the surface in the rigid body's frame (centre of mass, principal axes).
    Rigid { rigid: usize, mesh: SurfaceMesh },
    /// Deformable: bound to the body's particles at rest (skinned on the host by
    /// [`BodySurfaces::update`], or by the renderer on the device, [`DeviceDraw`]).
    Skinned { skin: Skin, first: usize, count: usize },
}

/// The surface of `shape` in its own frame, filled as the scene says. Curved shapes get `segments` around;
/// flat and straight parts are cut into edges of at most `max_edge`.
pub fn shape_surface(shape: &Shape, shell: Option<Shell>, tess: &Tessellation) -> SurfaceMesh {
    match shape {
        Shape::Box { half_extents } => SurfaceMesh::cuboid(*half_extents, shell, tess),
        Shape::Sphere { radius } => SurfaceMesh::sphere(*radius, shell, tess),
        Shape::Cylinder { radius, half_height } => SurfaceMesh::cylinder(*radius, *half_height, shell, tess),
        Shape::Capsule { radius, half_height } => SurfaceMesh::capsule(*radius, *half_height, shell, tess),
        // A mesh shell is drawn as the mesh's own surface (seen from both sides through a cut-away).
        Shape::Mesh(m) => SurfaceMesh::from_triangles(&m.vertices, &m.triangles, CREASE_DEGREES),
    }
}

impl BodySurfaces {
    /// Surfaces for the bodies of `desc` as built into `model` (whose `state` is still the initial one).
    /// Bodies that do not match the description one to one get none (their particles are drawn).
    pub fn new(desc: &SceneDesc, model: &Model, state: &State) -> Self {
        let mut items = Vec::new();
        let empty = |items| Self { items, edge_positions: Vec::new(), edge_body: Vec::new() };
        if desc.bodies.len() != model.bodies().len() {
            return empty(items);
        }
        let s = model.solver().spacing;
        for (b, (d, body)) in desc.bodies.iter().zip(model.bodies()).enumerate() {
            let shell = d.fill.shell_thickness.map(|t| Shell { thickness: t, open_top: d.fill.open_top });
            let placed = Affine3A::from_rotation_translation(d.rotation, d.position);
            let motion = match body.state {
                MatterState::Fluid => continue,
                MatterState::Static => {
                    let tess = Tessellation { segments: 64, max_edge: f32::INFINITY };
                    Motion::Fixed(shape_surface(&d.shape, shell, &tess).transformed(&placed))
                }
                MatterState::Rigid => {
                    let Some(rigid) = body.rigid.filter(|&k| k < state.rigids.len()) else { continue };
                    let tess = Tessellation { segments: 48, max_edge: f32::INFINITY };
                    // Shape frame -> body frame: the initial pose undone after the placement.
                    let local = rigid_pose(state, rigid).inverse() * placed;
                    Motion::Rigid { rigid, mesh: shape_surface(&d.shape, shell, &tess).transformed(&local) }
                }
                MatterState::Deformable => {
                    // Vertices about a spacing apart, so the surface bends with the particles.
                    let tess = Tessellation { segments: 48, max_edge: s };
                    let rest = shape_surface(&d.shape, shell, &tess).transformed(&placed);
                    let r = body.particles.clone();
                    let skin = Skin::bind(rest, &model.particles().rest_position[r.clone()], 2.0 * s, 2.0 * s);
                    Motion::Skinned { skin, first: r.start, count: r.len() }
                }
            };
            let wall = body.state == MatterState::Static && shell.is_some();
            items.push(BodySurface { body: b as u32, wall, motion });
        }
        empty(items)
    }

    /// Moves the skinned surfaces with the particles (rigid poses are read in [`BodySurfaces::instances`]).
    /// `rest`: the model's rest positions (`Model::rest_position`).
    /// The particles along each tear are kept for [`BodySurfaces::edges`].
    pub fn update(&mut self, rest: &[Vec3], positions: &[Vec3], rotations: &[Quat]) {
        self.edge_positions.clear();
        self.edge_body.clear();
        for item in &mut self.items {
            if let Motion::Skinned { skin, first, count } = &mut item.motion {
                let r = *first..*first + *count;
                if r.end <= positions.len() && r.end <= rotations.len() && r.end <= rest.len() {
                    skin.deform(&positions[r.clone()], &rotations[r.clone()], &rest[r]);
                    for &j in skin.torn_particles() {
                        self.edge_positions.push(positions[*first + j as usize]);
                        self.edge_body.push(item.body);
                    }
                }
            }
        }
    }

    /// The torn edges of the skinned bodies as of the last update: particles the renderer draws with its
    /// screen-space surface where the skinned surface has lost its triangles.
    pub fn edges(&self) -> RenderParticles<'_> {
        RenderParticles { positions: &self.edge_positions, body: &self.edge_body }
    }

    /// The surfaces to draw, rigid ones at `poses` (per rigid body: centre of mass and orientation).
    pub fn instances<'a>(&'a self, poses: &[(Vec3, Quat)]) -> Vec<SurfaceInstance<'a>> {
        self.instances_but_device_skins(poses, false)
    }

    /// [`BodySurfaces::instances`], without the skinned surfaces when `device_skins` (those are
    /// [`BodySurfaces::device_skins`]).
    fn instances_but_device_skins<'a>(&'a self, poses: &[(Vec3, Quat)], device_skins: bool) -> Vec<SurfaceInstance<'a>> {
        self.items
            .iter()
            .filter_map(|item| {
                let (mesh, transform) = match &item.motion {
                    Motion::Fixed(m) => (m, Affine3A::IDENTITY),
                    Motion::Rigid { rigid, mesh } => {
                        let &(p, q) = poses.get(*rigid)?;
                        (mesh, Affine3A::from_rotation_translation(q, p))
                    }
                    Motion::Skinned { .. } if device_skins => return None,
                    Motion::Skinned { skin, .. } => (skin.mesh(), Affine3A::IDENTITY),
                };
                Some(SurfaceInstance { body: item.body, mesh, transform, wall: item.wall })
            })
            .collect()
    }

    /// The skinned surfaces, for the renderer to deform on the device from the backend's position buffer
    /// and `rotations` (with their tears and torn edges).
    fn device_skins<'a>(&'a self, rotations: &'a tactus_render::wgpu::Buffer) -> Vec<DeviceSkin<'a>> {
        self.items
            .iter()
            .filter_map(|item| match &item.motion {
                Motion::Skinned { skin, first, .. } => Some(DeviceSkin { body: item.body, skin, first: *first as u32, rotations }),
                _ => None,
            })
            .collect()
    }

    /// Whether any body is a container wall (a static shell).
    pub fn has_walls(&self) -> bool {
        self.items.iter().any(|i| i.wall)
    }
}

/// Drawing the particles from a GPU backend's buffers (`tactus render` and `tactus view` with
/// `--backend gpu`): the draw source. The skinned surfaces are deformed by the renderer on the device
/// ([`DeviceSkin`]): nothing is read back per frame (docs/gpu.md).
pub struct DeviceDraw {
    pub source: tactus_gpu::DrawSource,
}

impl DeviceDraw {
    pub fn new(source: tactus_gpu::DrawSource) -> Self {
        Self { source }
    }

    /// Follows a published draw source: a new one (a new backend after a reset) starts afresh; none (the
    /// CPU) drops it.
    pub fn follow(current: &mut Option<DeviceDraw>, published: &Option<tactus_gpu::DrawSource>) {
        match published {
            Some(source) if !current.as_ref().is_some_and(|d| d.source.same_buffers(source)) => {
                *current = Some(DeviceDraw::new(source.clone()));
            }
            Some(_) => {}
            None => *current = None,
        }
    }

    /// The surfaces the host draws (rigid ones at `poses`) and the skinned ones, which the renderer
    /// deforms on the device from the source's buffers.
    pub fn surfaces<'a>(
        &'a self,
        surfaces: &'a BodySurfaces,
        poses: &[(Vec3, Quat)],
    ) -> (Vec<SurfaceInstance<'a>>, Vec<DeviceSkin<'a>>) {
        (surfaces.instances_but_device_skins(poses, true), surfaces.device_skins(&self.source.rotation))
    }
}

/// Centre of mass and orientation of each rigid body of `state`, in single precision.
pub fn rigid_poses(state: &State) -> Vec<(Vec3, Quat)> {
    state.rigids.iter().map(|r| (r.position.as_vec3(), r.orientation.as_quat().normalize())).collect()
}

fn rigid_pose(state: &State, k: usize) -> Affine3A {
    let r = &state.rigids[k];
    Affine3A::from_rotation_translation(r.orientation.as_quat().normalize(), r.position.as_vec3())
}
