//! Fault injection on the UDP device (docs/protocol.md, "Silence and reconnection"): a peer written
//! here from the protocol plays a stiff 6-DoF device that presses the proxy into the ground; it goes
//! silent, comes back from the same port or a new one, restarts its sequence, drifts its clock or
//! connects late. Each scenario runs the real session (HapticSession in Mode::RealTime with the real
//! UdpDevice, stepping a small scene on loopback). Nothing asserts timing: the assertions are on
//! what the peer received (every servo_cf, with tactus' own timestamps), on the proxy's path and on
//! the session's statistics, with generous bounds.

mod common;

use common::*;
use glam::{DQuat, DVec3};
use std::net::{SocketAddr, UdpSocket};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use tactus_core::*;
use tactus_haptics::udp::{decode_servo_cf, encode_measured, Measured, ServoCf, UdpConfig, UdpDevice};
use tactus_haptics::{DeviceState, HapticConfig, HapticReport, HapticSession, Mode, Pose, Twist};

/// What the peer does, in seconds of the test's clock.
#[derive(Clone, Copy)]
struct Script {
    /// The first datagram goes out at this time.
    start: f64,
    /// No datagram is sent in [from, to).
    silent: Option<(f64, f64)>,
    /// From this time on, datagrams go out from a second socket (a new port).
    new_port_at: Option<f64>,
    /// At this time the second socket sends a few datagrams, while the first is still the peer.
    knock_at: Option<f64>,
    /// From this time on, the sequence restarts at 1 and the clock at 0 (a restarted client).
    restart_at: Option<f64>,
    /// The peer's clock runs at this rate of the real one (1.01: 1% fast).
    clock_rate: f64,
    /// The handle goes down by this much over 0.3 s (from 0.05 s after `start`), m.
    press: f64,
    end: f64,
}

impl Script {
    fn new(end: f64) -> Self {
        Script { start: 0.0, silent: None, new_port_at: None, knock_at: None, restart_at: None, clock_rate: 1.0, press: 0.035, end }
    }

    /// The handle's position and velocity in the device frame (an arbitrary origin: the workspace's
    /// automatic offset maps the first position onto the proxy).
    fn handle(&self, t: f64) -> (DVec3, DVec3) {
        let origin = DVec3::new(0.1, 0.2, -0.05);
        let s = ((t - self.start - 0.05) / 0.3).clamp(0.0, 1.0);
        let v = if s > 0.0 && s < 1.0 { -self.press / 0.3 } else { 0.0 };
        (origin - DVec3::Y * self.press * s, DVec3::Y * v)
    }
}

/// One servo_cf as the peer received it.
#[derive(Clone, Copy, Debug)]
struct Reply {
    /// The test clock at reception, s.
    at: f64,
    /// 0: the first socket, 1: the second.
    socket: usize,
    msg: ServoCf,
}

#[derive(Default)]
struct PeerLog {
    replies: Vec<Reply>,
    /// (time, socket, sequence number) of every measured sent.
    sent: Vec<(f64, usize, u32)>,
}

/// The device, following docs/protocol.md: a `measured` every millisecond to the engine, every
/// `servo_cf` that comes back recorded.
fn spawn_peer(engine: SocketAddr, t0: Instant, script: Script) -> JoinHandle<PeerLog> {
    let sockets = [UdpSocket::bind("127.0.0.1:0").unwrap(), UdpSocket::bind("127.0.0.1:0").unwrap()];
    for s in &sockets {
        s.set_nonblocking(true).unwrap();
    }
    std::thread::spawn(move || {
        let mut log = PeerLog::default();
        let mut buf = [0u8; 256];
        let mut seq = 0u32;
        let mut restarted = false;
        let mut knocked = false;
        let mut next = 0.0;
        loop {
            let t = t0.elapsed().as_secs_f64();
            for (i, s) in sockets.iter().enumerate() {
                while let Ok((n, _)) = s.recv_from(&mut buf) {
                    let msg = decode_servo_cf(&buf[..n]).expect("tactus sends valid servo_cf datagrams");
                    log.replies.push(Reply { at: t, socket: i, msg });
                }
            }
            if t >= script.end {
                return log;
            }
            if t < next {
                std::thread::sleep(Duration::from_secs_f64((next - t).min(5e-4)));
                continue;
            }
            next += 1e-3;
            if next < t - 0.01 {
                next = t;
            }
            let (position, linear) = script.handle(t);
            let state = DeviceState { pose: Pose { position, orientation: DQuat::IDENTITY }, twist: Twist { linear, angular: DVec3::ZERO }, buttons: 0 };
            if script.knock_at.is_some_and(|k| t >= k) && !knocked {
                knocked = true;
                for i in 0..5 {
                    let m = Measured { seq: 1_000_000 + i, timestamp: t, state };
                    sockets[1].send_to(&encode_measured(&m), engine).unwrap();
                }
            }
            if t < script.start || script.silent.is_some_and(|(a, b)| t >= a && t < b) {
                continue;
            }
            let mut clock = t;
            if let Some(r) = script.restart_at {
                if t >= r {
                    if !restarted {
                        restarted = true;
                        seq = 0;
                    }
                    clock = t - r;
                }
            }
            seq = seq.wrapping_add(1);
            let socket = if script.new_port_at.is_some_and(|p| t >= p) { 1 } else { 0 };
            let m = Measured { seq, timestamp: clock * script.clock_rate, state };
            sockets[socket].send_to(&encode_measured(&m), engine).unwrap();
            log.sent.push((t, socket, seq));
        }
    })
}

struct Outcome {
    /// (test clock, proxy centre of mass) after every step.
    path: Vec<(f64, DVec3)>,
    report: HapticReport,
    peer: PeerLog,
    config: HapticConfig,
    start: DVec3,
}

impl Outcome {
    fn counter(&self, name: &str) -> u64 {
        self.report.stats.device_counters[name]
    }

    /// Replies sorted by tactus' sequence number, received in [from, to) of the test clock, on `socket`.
    fn replies(&self, from: f64, to: f64, socket: usize) -> Vec<Reply> {
        let mut r: Vec<Reply> = self.peer.replies.iter().copied().filter(|r| r.at >= from && r.at < to && r.socket == socket).collect();
        r.sort_by_key(|r| r.msg.seq);
        r
    }

    fn proxy_at(&self, t: f64) -> DVec3 {
        self.path.iter().take_while(|(at, _)| *at <= t).last().map_or(self.start, |p| p.1)
    }

    /// Largest distance of the proxy from `p` over [from, to) of the test clock.
    fn max_distance(&self, p: DVec3, from: f64, to: f64) -> f64 {
        self.path.iter().filter(|(t, _)| *t >= from && *t < to).map(|(_, x)| (*x - p).length()).fold(0.0, f64::max)
    }
}

/// A probe sphere 2 cm above a static ground slab: the peer presses it into the ground.
fn run(script: Script) -> Outcome {
    let (model, mut state) = build(&probe_over_ground()).unwrap();
    let start = state.rigids[0].position;
    let dev = UdpDevice::open(UdpConfig::new("127.0.0.1:0".parse().unwrap(), None)).unwrap();
    let engine = dev.local_addr();
    let mut config = HapticConfig::new("probe");
    // The simulation's watchdog is not under test: a shared machine may stall the simulation thread
    // for tens of milliseconds, which would add watchdog fades to the device's.
    config.safety.watchdog_s = 0.5;
    let t0 = Instant::now();
    let peer = spawn_peer(engine, t0, script);
    let mut session = HapticSession::new(&model, &state, &config, Box::new(dev), Mode::RealTime).unwrap();
    let mut path = Vec::with_capacity(20_000);
    while !peer.is_finished() {
        session.step(&model, &mut state).unwrap_or_else(|e| panic!("a dropout must never end a run: {e}"));
        path.push((t0.elapsed().as_secs_f64(), state.rigids[0].position));
        session.pace(state.time);
    }
    let report = session.finish();
    let peer = peer.join().unwrap();
    let st = &report.stats;
    println!(
        "{} ticks at {:.0} Hz, {} steps; device errors {} ({:?}); energy final {:.3e} J, min {:.3e} J; counters {:?}",
        st.ticks, st.achieved_rate_hz, st.simulation_steps, st.device_errors, st.first_device_error, st.passivity_energy_final_j,
        st.passivity_energy_min_j, st.device_counters
    );
    Outcome { path, report, peer, config, start }
}

/// Every wrench the peer got is finite and within the limits.
fn check_wrenches(o: &Outcome) {
    let l = o.report.stats.limits.unwrap();
    for r in &o.peer.replies {
        let w = r.msg.wrench;
        assert!(w.is_finite());
        assert!(w.force.length() <= l.max_force * (1.0 + 1e-12) && w.torque.length() <= l.max_torque * (1.0 + 1e-12), "{r:?}");
    }
}

/// From one reply to the next the force changed by no more than the rate limit allows over the time
/// between them (tactus' timestamps, plus a millisecond for the time from a tick to its write).
fn check_rate(replies: &[Reply], o: &Outcome) {
    let l = o.report.stats.limits.unwrap();
    for p in replies.windows(2) {
        let dt = (p[1].msg.timestamp - p[0].msg.timestamp).max(0.0) + 1e-3;
        let df = (p[1].msg.wrench.force - p[0].msg.wrench.force).length();
        assert!(df <= l.max_force_rate * dt + 1e-9, "a step of {df} N in {dt} s: {:?} -> {:?}", p[0], p[1]);
    }
}

/// The wrench in `replies` (from the device's last datagram on) falls monotonically to exactly zero
/// and stays there, and it is a fade, not a step: several ticks lie between 90% and 10% of where it
/// started. For the device's timeout (50 ms after the last datagram was received) the last state is
/// still rendered against the proxy, so the monotone fall is checked from 55 ms after the first reply
/// that used the newest datagram (that reply is written after the datagram was received: tactus'
/// timestamps bound the time of the timeout from above, plus 5 ms for a tick's read before its write).
fn check_fade(replies: &[Reply], before: f64, o: &Outcome) {
    check_rate(replies, o);
    let f: Vec<f64> = replies.iter().map(|r| r.msg.wrench.force.length()).collect();
    assert!(!f.is_empty());
    let newest = replies.iter().map(|r| r.msg.ack).max().unwrap();
    let used = replies.iter().find(|r| r.msg.ack == newest).unwrap().msg.timestamp;
    let fade = replies.iter().position(|r| r.msg.timestamp > used + 0.055).expect("replies after the timeout");
    for (i, w) in f.windows(2).enumerate().skip(fade) {
        assert!(w[1] <= w[0] + 1e-6, "the force rose during the fade, {} -> {} N at reply {i}: {:?}", w[0], w[1], &f[i.saturating_sub(3)..(i + 5).min(f.len())]);
    }
    let zero_from = f.iter().position(|x| *x == 0.0).expect("the force faded to zero");
    assert!(f[zero_from..].iter().all(|x| *x == 0.0));
    // A fade, not a step, judged on tactus' own timestamps rather than on tick counts (a loaded machine
    // can stall the haptic thread for tens of milliseconds, and the fade follows time, not ticks): the
    // law ½(1 + cos(π s / 0.1 s)) takes 59 ms from 90% to 10%; a step, even through the rate limit
    // (full scale in 5 ms), takes at most 5 ms.
    let last_high = f.iter().rposition(|x| *x >= 0.9 * before).expect("the fade starts at the pressing force");
    let first_low = last_high + f[last_high..].iter().position(|x| *x <= 0.1 * before).expect("the fade reaches 10%");
    let span = replies[first_low].msg.timestamp - replies[last_high].msg.timestamp;
    let between = first_low - last_high - 1;
    assert!(span >= 0.03, "a fade, not a step: {span} s ({between} ticks) from 90% to 10% of {before} N");
    println!("fade: {:.1} ms ({between} ticks) from 90% to 10% of {before:.3} N; checked monotone from reply {fade}, zero from reply {zero_from}", span * 1e3);
}

/// `replies` from when the device speaks again: the force comes back through the soft start, never
/// above the ramp max_force · (t − t_first) / ramp_s, and back above half of `before`.
fn check_ramp(replies: &[Reply], before: f64, o: &Outcome) {
    let l = o.report.stats.limits.unwrap();
    let ramp = o.config.safety.ramp_s;
    let first = replies.iter().position(|r| r.msg.wrench.force.length() > 0.0).expect("the force comes back");
    check_rate(replies, o);
    let t1 = replies[0].msg.timestamp;
    for r in &replies[first..] {
        // 20 ms of slack for the first tick's period (the gain rises by period / ramp_s per tick).
        let f = r.msg.wrench.force.length();
        let cap = l.max_force * ((r.msg.timestamp - t1) + 0.02) / ramp;
        assert!(f <= cap + 1e-9, "{f} N {} s after the device spoke again, above the soft start's {cap} N", r.msg.timestamp - t1);
    }
    let back = replies[first..].iter().map(|r| r.msg.wrench.force.length()).fold(0.0, f64::max);
    assert!(back > 0.5 * before, "the force came back to {back} N of {before} N");
    println!("ramp: back to {back:.3} N of {before:.3} N");
}

/// The mean force the peer got over [from, to).
fn mean_force(o: &Outcome, from: f64, to: f64, socket: usize) -> f64 {
    let r = o.replies(from, to, socket);
    assert!(!r.is_empty(), "replies in [{from}, {to})");
    r.iter().map(|r| r.msg.wrench.force.length()).sum::<f64>() / r.len() as f64
}

/// The peer presses the proxy into the ground, falls silent for 2 s and comes back: the run goes on,
/// the proxy holds, the wrench fades smoothly to zero and then ramps back through the soft start.
#[test]
fn a_two_second_silence_fades_the_wrench_holds_the_proxy_and_recovers() {
    let (a, b) = (1.2, 3.2);
    let script = Script { silent: Some((a, b)), ..Script::new(4.6) };
    let o = run(script);
    let st = &o.report.stats;
    assert_eq!(st.device_errors, 0, "a silence is not a device error: {:?}", st.first_device_error);
    let before = mean_force(&o, a - 0.3, a, 0);
    assert!(before > 1.0, "pressing: {before} N");
    // The proxy holds where it was when the device fell silent (within 1 cm: in fact much closer).
    let p = o.proxy_at(a);
    let drift = o.max_distance(p, a, b);
    println!("proxy at silence {p}; moved at most {:.2e} m during the silence", drift);
    assert!(drift < 0.01, "the proxy moved {drift} m while the device was silent");
    assert!(p.y < o.start.y - 0.005, "it was pressed down into the ground: {} -> {}", o.start.y, p.y);
    check_wrenches(&o);
    check_fade(&o.replies(a, b, 0), before, &o);
    check_ramp(&o.replies(b, script.end, 0), before, &o);
    // The energy the observer reports stays finite; a silence adds nothing to it.
    assert!(st.passivity_energy_final_j.is_finite() && st.passivity_energy_min_j.is_finite());
    assert!(o.counter("udp_silences") >= 1);
    // The summary counts the silence as silent ticks and one fade (the 50 ms hold is not silent): at
    // least 1.5 s of the 2 s at 1 kHz, allowing for a loaded machine's stalls.
    assert!(st.device_fades >= 1 && st.device_silent_ticks >= 1500, "fades {}, silent ticks {}", st.device_fades, st.device_silent_ticks);
    // Silent for 2 s, longer than the release timeout: the peer came back as a new session.
    assert!(o.counter("udp_sessions") >= 2, "{:?}", st.device_counters);
}

/// Silent longer than the release timeout, the device comes back from a new port: accepted as the new
/// peer (the wrench goes to it and ramps up). A datagram from that port before the timeout was
/// foreign, and answered by nothing.
#[test]
fn a_peer_from_a_new_port_is_accepted_after_the_timeout() {
    let (a, b) = (0.8, 2.0);
    let script = Script { silent: Some((a, b)), new_port_at: Some(b), knock_at: Some(a + 0.15), ..Script::new(3.2) };
    let o = run(script);
    assert_eq!(o.report.stats.device_errors, 0, "{:?}", o.report.stats.first_device_error);
    let before = mean_force(&o, a - 0.3, a, 0);
    assert!(before > 1.0, "pressing: {before} N");
    assert!(o.counter("udp_foreign") >= 1, "the knock before the timeout is foreign: {:?}", o.report.stats.device_counters);
    assert!(o.replies(0.0, b, 1).is_empty(), "nothing is sent to the new port before it is the peer");
    let new = o.replies(b, script.end, 1);
    assert!(new.len() > 100, "the new port is served: {} replies", new.len());
    assert!(new.iter().any(|r| r.msg.ack > 0 && o.peer.sent.iter().any(|s| s.1 == 1 && s.2 == r.msg.ack)), "acks name the new port's datagrams");
    // The old port got the fade down to zero, and nothing once the new peer was taken.
    let old = o.replies(0.0, script.end, 0);
    assert_eq!(old.last().unwrap().msg.wrench.force.length(), 0.0);
    assert!(old.iter().all(|r| r.msg.seq < new[0].msg.seq));
    check_wrenches(&o);
    check_fade(&o.replies(a, b, 0), before, &o);
    check_ramp(&new, before, &o);
    assert!(o.max_distance(o.proxy_at(a), a, b) < 0.01);
    assert!(o.counter("udp_sessions") >= 2);
}

/// A client that restarts (sequence from 1, clock from 0) without pausing: its datagrams are out of
/// order until the old session has been silent for the release timeout; then it is accepted and the
/// wrench ramps back.
#[test]
fn a_peer_restarting_its_sequence_at_one_is_accepted() {
    let r = 1.0;
    let script = Script { restart_at: Some(r), ..Script::new(2.6) };
    let o = run(script);
    assert_eq!(o.report.stats.device_errors, 0, "{:?}", o.report.stats.first_device_error);
    let before = mean_force(&o, r - 0.3, r, 0);
    assert!(before > 1.0, "pressing: {before} N");
    assert!(o.counter("udp_out_of_order") > 10, "{:?}", o.report.stats.device_counters);
    assert!(o.counter("udp_sessions") >= 2);
    // Acks after the restart name restarted sequence numbers (far below the ~1000 sent before).
    let after = o.replies(r, script.end, 0);
    let last = after.last().unwrap();
    let restarted_sent = o.peer.sent.iter().filter(|s| s.0 >= r).count() as u32;
    assert!(last.msg.ack > 0 && last.msg.ack <= restarted_sent, "ack {} of {} restarted datagrams", last.msg.ack, restarted_sent);
    // Until the restart is accepted, the wrench fades; then it ramps back through the soft start.
    let old_last = o.peer.sent.iter().filter(|s| s.0 < r).map(|s| s.2).max().unwrap();
    let accepted = after.iter().position(|x| x.msg.ack != old_last).expect("the restarted client is accepted");
    check_wrenches(&o);
    check_fade(&after[..accepted], before, &o);
    check_ramp(&after[accepted..], before, &o);
    assert!(o.max_distance(o.proxy_at(r), r, after[accepted].at) < 0.01);
}

/// A clock 1% fast or slow: 6.5 s of datagrams drift 65 ms against the receiver's clock, more than the
/// 50 ms of lateness allowed against a fixed reference. The reference follows: the peer is served to
/// the end (its last datagrams are acknowledged) and almost nothing is judged stale.
fn drifting_clock(rate: f64) {
    let script = Script { clock_rate: rate, press: 0.0, ..Script::new(6.5) };
    let o = run(script);
    let st = &o.report.stats;
    assert_eq!(st.device_errors, 0, "{:?}", st.first_device_error);
    let sent = o.peer.sent.len() as u64;
    let stale = o.counter("udp_stale");
    assert!(stale * 20 < sent, "{stale} of {sent} datagrams judged stale");
    assert!(o.counter("udp_accepted") * 10 > sent * 9, "{:?}", st.device_counters);
    let late = o.replies(script.end - 0.5, script.end, 0);
    let newest = o.peer.sent.iter().filter(|s| s.0 < script.end - 0.5).map(|s| s.2).max().unwrap();
    assert!(late.iter().any(|r| r.msg.ack > newest), "datagrams of the last half second are used (acks {:?}..)", late.first().map(|r| r.msg.ack));
}

#[test]
fn a_clock_one_percent_slow_is_never_locked_out() {
    drifting_clock(0.99);
}

#[test]
fn a_clock_one_percent_fast_is_never_locked_out() {
    drifting_clock(1.01);
}

/// The device's first datagram comes after 1 s: no device error; meanwhile the proxy waits at its
/// initial pose (held by the coupling, its weight compensated) and the wrench is zero; then the
/// soft start brings the force in.
#[test]
fn a_peer_that_connects_late_is_not_an_error() {
    let s = 1.0;
    let script = Script { start: s, ..Script::new(2.6) };
    let o = run(script);
    let st = &o.report.stats;
    assert_eq!(st.device_errors, 0, "{:?}", st.first_device_error);
    assert!(st.first_device_error.is_none());
    assert!(o.replies(0.0, s, 0).is_empty(), "no peer yet, nothing sent");
    assert!(o.max_distance(o.start, 0.0, s) < 0.01, "the proxy waits where it starts");
    assert_eq!(o.counter("udp_sessions"), 1);
    let replies = o.replies(s, script.end, 0);
    // It presses 3.5 cm down once it speaks: the force comes in through the soft start.
    check_wrenches(&o);
    check_ramp(&replies, 1.0, &o);
}
