//! The haptic loop (admittance mode, multi-rate, as in the paper's section 4.1) and the
//! [`HapticSession`] the simulation thread uses: its settings ([`config`]), the haptic tick and the
//! thread that runs it ([`tick`]), the simulation's end of the exchange ([`session`]). Stop signals:
//! [`crate::signals`].
//!
//! Each haptic tick ([`HapticCore::tick`]): read the device, map it to the world, publish it for the
//! simulation; compute the coupling wrench on the proxy from the newest proxy state; passivity
//! controller; the user feels its opposite, which goes through the safety filter to the device; the
//! passivity observer integrates the power at the coupling port with the wrench sent.
//!
//! Each simulation step ([`HapticSession::step`]): the same coupling from the newest device state and the
//! current proxy state (saturated to the device's limits) is applied to the proxy as an external
//! wrench (eq. 8-9), with the proxy's weight compensated unless configured otherwise; after the step the
//! proxy state is published.
//!
//! The two sides exchange only the newest samples through [`crate::slots`] (wait-free triple buffers):
//! no lock is held across a step and the haptic thread never waits on the simulation.
//!
//! Two modes: [`Mode::RealTime`] runs the core in its own thread on the wall clock at `rate_hz`;
//! [`Mode::Lockstep`] ticks it from the simulation thread on simulated time (deterministic: tests and
//! headless runs of the simulated user).

pub mod config;
pub mod session;
pub mod tick;

pub use config::{HapticConfig, HapticError, HapticLog, Mode};
pub use session::{HapticReport, HapticSession};
pub use tick::{DeviceSample, HapticCore, ProxySample};
