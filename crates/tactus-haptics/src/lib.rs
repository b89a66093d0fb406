//! tactus-haptics: 6-DoF haptic rendering with an SPH proxy (paper section 4.1).
//!
//! A rigid body of the scene is the proxy. A 6-DoF virtual coupling ([`coupling`]) joins it to a
//! device ([`device::Device`]: the simulated user [`sim`], the mouse [`pointer`], the network device [`udp`], or a vendor SDK
//! loaded at run time, [`vendors`]). A haptic loop at 1 kHz ([`haptic_loop`]) computes the coupling from
//! the newest proxy state, filters it for safety ([`safety`]), watches its passivity ([`passivity`]) and
//! sends the opposite wrench to the device; the simulation applies the same coupling to the proxy each
//! step. The two threads exchange the newest samples through wait-free slots ([`slots`]). [`setup::open`]
//! turns a scene's `[haptics]` table and a `--device` spec into a running [`HapticSession`]. Formulas,
//! defaults, units and frames: docs/haptics.md.

pub mod coupling;
pub mod device;
pub mod devices;
pub mod fault;
pub mod haptic_loop;
pub mod local_model;
pub mod log_writer;
pub mod passivity;
pub mod pointer;
pub mod priority;
pub mod report;
pub mod safety;
pub mod setup;
pub mod signals;
pub mod sim;
pub mod slots;
pub mod udp;
pub mod vendors;

pub use coupling::{CouplingGains, GainOverrides, Workspace};
pub use device::{Device, DeviceError, DeviceLimits, DeviceSpec, DeviceState, LimitOverrides, Pose, Twist, Wrench};
pub use haptic_loop::{HapticConfig, HapticCore, HapticError, HapticLog, HapticReport, HapticSession, Mode};
pub use signals::{install as install_ctrlc_handler, interrupted};
pub use priority::Scheduling;
pub use report::{write_csv, HapticStats, LogRow};
pub use pointer::{PointerDevice, PointerTarget};
pub use safety::SafetyConfig;
