//! Zero wrench on device errors, on non-finite readings, on shutdown and when the haptic core is
//! dropped, with a scripted test device that records every wrench it is sent.

mod common;

use common::*;
use glam::{DQuat, DVec3};
use std::sync::{Arc, Mutex};
use tactus_core::*;
use tactus_haptics::sim::{sim_limits, HandModel, SimDevice, Trajectory};
use tactus_haptics::{Device, DeviceError, DeviceLimits, DeviceState, HapticSession, Mode, Wrench};

#[derive(Default)]
struct Record {
    writes: Vec<Wrench>,
    closed: bool,
}

/// The simulated user, but with faults injected by tick number: a read error, or a NaN pose.
struct Faulty {
    inner: SimDevice,
    reads: u64,
    error_at: Vec<u64>,
    nan_at: Vec<u64>,
    record: Arc<Mutex<Record>>,
}

impl Device for Faulty {
    fn name(&self) -> &str {
        "faulty"
    }
    fn limits(&self) -> DeviceLimits {
        sim_limits()
    }
    fn read(&mut self, now: f64) -> Result<DeviceState, DeviceError> {
        self.reads += 1;
        let mut s = self.inner.read(now)?;
        if self.error_at.contains(&self.reads) {
            return Err(DeviceError::Device { device: "faulty".into(), message: "injected".into() });
        }
        if self.nan_at.contains(&self.reads) {
            s.pose.position.x = f64::NAN;
        }
        Ok(s)
    }
    fn write(&mut self, w: &Wrench) -> Result<(), DeviceError> {
        self.record.lock().unwrap().writes.push(*w);
        self.inner.write(w)
    }
    fn close(&mut self) -> Result<(), DeviceError> {
        self.record.lock().unwrap().closed = true;
        self.inner.close()
    }
}

#[test]
fn faults_give_zero_wrench_and_shutdown_leaves_zero() {
    let (model, mut state) = build(&probe_over_ground()).unwrap();
    let start = state.rigids[0].position;
    let traj = Trajectory::new(vec![key(0.0, start, DQuat::IDENTITY), key(0.3, start - DVec3::new(0.0, 0.035, 0.0), DQuat::IDENTITY)]).unwrap();
    let record = Arc::new(Mutex::new(Record::default()));
    let dev = Faulty {
        inner: SimDevice::new(traj, HandModel::default(), sim_limits()),
        reads: 0,
        error_at: vec![600],
        nan_at: vec![700],
        record: record.clone(),
    };
    let mut session = HapticSession::new(&model, &state, &config("probe"), Box::new(dev), Mode::Lockstep).unwrap();
    run(&model, &mut state, &mut session, 0.8, |_, _, _| {});
    let report = session.finish();
    let r = record.lock().unwrap();
    // Tick n is read n; its write follows. Pressing by then: well above zero before each fault.
    assert!(r.writes[598].force.length() > 1.0, "{:?}", r.writes[598]);
    assert_eq!(r.writes[599], Wrench::ZERO, "a read error sends zero at once");
    assert!(r.writes[698].force.length() > 0.0);
    assert_eq!(r.writes[699], Wrench::ZERO, "a non-finite reading sends zero at once");
    // After a fault the force comes back through the ramp, never in one jump.
    let limits = report.stats.limits.unwrap();
    for w in r.writes[600..690].windows(2) {
        assert!((w[1].force - w[0].force).length() <= limits.max_force_rate * 1e-3 + 1e-9);
    }
    assert_eq!(report.stats.device_errors, 2);
    assert!(report.stats.first_device_error.as_deref().unwrap().contains("injected"));
    assert_eq!(*r.writes.last().unwrap(), Wrench::ZERO, "shutdown leaves zero wrench");
    assert!(r.closed);
}

#[test]
fn dropping_a_session_leaves_zero_wrench() {
    let (model, mut state) = build(&probe_over_ground()).unwrap();
    let start = state.rigids[0].position;
    let traj = Trajectory::new(vec![key(0.0, start, DQuat::IDENTITY), key(0.2, start - DVec3::new(0.0, 0.035, 0.0), DQuat::IDENTITY)]).unwrap();
    let record = Arc::new(Mutex::new(Record::default()));
    let dev = Faulty { inner: SimDevice::new(traj, HandModel::default(), sim_limits()), reads: 0, error_at: vec![], nan_at: vec![], record: record.clone() };
    {
        let mut session = HapticSession::new(&model, &state, &config("probe"), Box::new(dev), Mode::Lockstep).unwrap();
        run(&model, &mut state, &mut session, 0.5, |_, _, _| {});
        assert!(session.device_sample().sent.force.length() > 1.0);
        // Dropped without finish (an early return, a panic unwinding).
    }
    let r = record.lock().unwrap();
    assert_eq!(*r.writes.last().unwrap(), Wrench::ZERO);
    assert!(r.closed);
}
