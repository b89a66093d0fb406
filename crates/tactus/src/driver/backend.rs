//! Which backend steps the world: chosen here, in one place, for every command.

use std::sync::atomic::{AtomicU8, Ordering};

use tactus_core::{Backend, CpuBackend, Model, State};

/// The backends this build can step with.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[repr(u8)]
pub enum BackendChoice {
    /// The CPU step of tactus-core, parallel with rayon.
    #[default]
    Cpu = 0,
    /// The step on a GPU through wgpu compute (crates/tactus-gpu, docs/gpu.md).
    Gpu = 1,
}

impl BackendChoice {
    /// Every backend of this build.
    pub const ALL: [BackendChoice; 2] = [BackendChoice::Cpu, BackendChoice::Gpu];

    /// The backend the commands of this process step with ([`BackendChoice::choose`]; CPU unless told).
    pub fn chosen() -> BackendChoice {
        let code = CHOSEN.load(Ordering::Relaxed);
        Self::ALL.into_iter().find(|b| *b as u8 == code).unwrap_or_default()
    }

    /// Makes `self` the backend of every command run from now on in this process (main, from the
    /// command line).
    pub fn choose(self) {
        CHOSEN.store(self as u8, Ordering::Relaxed);
    }
}

static CHOSEN: AtomicU8 = AtomicU8::new(BackendChoice::Cpu as u8);

/// The one place a backend is made: the world of `model` and `state`, stepped by `choice`.
pub fn make_backend(model: Model, state: State, choice: BackendChoice) -> Result<Box<dyn Backend>, String> {
    make_backend_drawn(model, state, choice, None).map(|(backend, _)| backend)
}

/// [`make_backend`], and for a backend on a GPU what a renderer on its device draws the particles from
/// without a read-back (docs/gpu.md). None on the CPU. `device`: a GPU backend runs on this device (the
/// viewer's window device, opened with the adapter's limits) instead of opening its own.
pub fn make_backend_drawn(
    model: Model,
    state: State,
    choice: BackendChoice,
    device: Option<(tactus_render::wgpu::Device, tactus_render::wgpu::Queue)>,
) -> Result<(Box<dyn Backend>, Option<tactus_gpu::DrawSource>), String> {
    match choice {
        BackendChoice::Cpu => Ok((Box::new(CpuBackend::new(model, state)), None)),
        BackendChoice::Gpu => {
            let made = match device {
                Some((device, queue)) => {
                    tactus_gpu::GpuBackend::on_gpu(model, state, tactus_gpu::Gpu::shared(device, queue), &Default::default())
                }
                None => tactus_gpu::GpuBackend::new(model, state),
            };
            match made {
                Ok(b) => {
                    let source = tactus_gpu::DrawSource::new(&b);
                    Ok((Box::new(b), Some(source)))
                }
                Err(e) => Err(format!("--backend gpu: {e}")),
            }
        }
    }
}
