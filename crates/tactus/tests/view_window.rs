//! `tactus view` in a real window: an X server without a screen (Xvfb) and Mesa's software Vulkan
//! driver. The viewer runs a few seconds, saves the presented frame and exits; the test looks at the
//! picture: the scene where the scene is, the panel where the panel is, text in the panel.
#![cfg(feature = "viewer")]

mod common;

use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use common::{tactus, temp_dir};

/// An Xvfb server on a free display, killed on drop.
struct Xvfb {
    child: Child,
    display: String,
}

impl Xvfb {
    fn start() -> Xvfb {
        // One test at a time picks and brings up its display: tests run in parallel threads of one
        // process (one pid, so one `base`), and two that both found display n free before either
        // server was up shared one server, and each other's windows and mouse.
        static STARTING: std::sync::Mutex<()> = std::sync::Mutex::new(());
        let _starting = STARTING.lock().unwrap_or_else(|e| e.into_inner());
        let found = Command::new("sh").args(["-c", "command -v Xvfb"]).output().map(|o| o.status.success()).unwrap_or(false);
        assert!(found, "Xvfb is needed for the viewer test: apt-get install xvfb (.ci/test installs it)");
        let base = 40 + (std::process::id() % 200);
        let n = (base..base + 100).find(|n| !PathBuf::from(format!("/tmp/.X11-unix/X{n}")).exists() && !PathBuf::from(format!("/tmp/.X{n}-lock")).exists()).expect("a free X display");
        let child = Command::new("Xvfb")
            .args([format!(":{n}").as_str(), "-screen", "0", "1280x800x24", "-nolisten", "tcp"])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("Xvfb starts");
        let socket = PathBuf::from(format!("/tmp/.X11-unix/X{n}"));
        let start = Instant::now();
        while !socket.exists() {
            assert!(start.elapsed() < Duration::from_secs(20), "Xvfb :{n} did not come up");
            std::thread::sleep(Duration::from_millis(50));
        }
        Xvfb { child, display: format!(":{n}") }
    }
}

impl Drop for Xvfb {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn scene(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenes").join(name)
}

/// Synthetic mouse input through the X server's XTest extension (libXtst, opened at run time).
struct XTest {
    _x11: libloading::Library,
    _xtst: libloading::Library,
    display: *mut std::ffi::c_void,
    motion: unsafe extern "C" fn(*mut std::ffi::c_void, i32, i32, i32, u64) -> i32,
    button: unsafe extern "C" fn(*mut std::ffi::c_void, u32, i32, u64) -> i32,
    flush: unsafe extern "C" fn(*mut std::ffi::c_void) -> i32,
}

impl XTest {
    fn open(display: &str) -> XTest {
        // Safety: the symbols are declared with their C signatures from X11/Xlib.h and X11/extensions/XTest.h.
        unsafe {
            let x11 = libloading::Library::new("libX11.so.6").expect("libX11.so.6");
            let xtst = libloading::Library::new("libXtst.so.6").expect("libXtst.so.6 (apt-get install libxtst6)");
            let open: libloading::Symbol<unsafe extern "C" fn(*const std::ffi::c_char) -> *mut std::ffi::c_void> = x11.get(b"XOpenDisplay").unwrap();
            let name = std::ffi::CString::new(display).unwrap();
            let dpy = open(name.as_ptr());
            assert!(!dpy.is_null(), "XOpenDisplay({display})");
            let motion = *xtst.get(b"XTestFakeMotionEvent").unwrap();
            let button = *xtst.get(b"XTestFakeButtonEvent").unwrap();
            let flush = *x11.get(b"XFlush").unwrap();
            XTest { _x11: x11, _xtst: xtst, display: dpy, motion, button, flush }
        }
    }

    fn move_to(&self, x: i32, y: i32) {
        // Safety: a valid display; screen -1 is the current one.
        unsafe {
            (self.motion)(self.display, -1, x, y, 0);
            (self.flush)(self.display);
        }
    }

    fn press(&self, button: u32, down: bool) {
        // Safety: as above.
        unsafe {
            (self.button)(self.display, button, down as i32, 0);
            (self.flush)(self.display);
        }
    }
}

/// `( x, y, z )` after `from` in the viewer's proxy line.
fn vec_after(line: &str, word: &str) -> [f64; 3] {
    let i = line.find(word).unwrap_or_else(|| panic!("{word:?} in {line:?}")) + word.len();
    let rest = &line[i..];
    let (a, b) = (rest.find('(').unwrap(), rest.find(')').unwrap());
    let v: Vec<f64> = rest[a + 1..b].split(',').map(|t| t.trim().parse().unwrap()).collect();
    [v[0], v[1], v[2]]
}

#[test]
fn the_viewer_window_shows_the_scene_and_the_panel_and_the_mouse_drives_the_proxy() {
    let x = Xvfb::start();
    let dir = temp_dir("view-window");
    let shot = dir.join("shot.png");
    let (w, h) = (960u32, 600u32);
    let mut child = tactus()
        .args(["view", scene("haptic-probe.toml").to_str().unwrap(), "--size", &format!("{w}x{h}"), "--exit-after", "5"])
        .arg("--screenshot")
        .arg(&shot)
        .env("DISPLAY", &x.display)
        .env("XDG_RUNTIME_DIR", &dir)
        .env_remove("WAYLAND_DISPLAY")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Wait for the first frame, then drag 120 pixels to the right over the scene (the window sits at
    // the origin of a screen without a window manager).
    let stderr = child.stderr.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel::<String>();
    let reader = std::thread::spawn(move || {
        use std::io::BufRead;
        let mut all = String::new();
        for line in std::io::BufReader::new(stderr).lines().map_while(Result::ok) {
            let _ = tx.send(line.clone());
            all.push_str(&line);
            all.push('\n');
        }
        all
    });
    let start = Instant::now();
    loop {
        match rx.recv_timeout(Duration::from_secs(60)) {
            Ok(line) if line.starts_with("view: window open") => break,
            Ok(_) => {}
            Err(_) => panic!("the viewer did not open its window within {:?}", start.elapsed()),
        }
    }
    let xt = XTest::open(&x.display);
    xt.move_to(300, 300);
    std::thread::sleep(Duration::from_millis(100));
    xt.press(1, true);
    for i in 1..=12 {
        std::thread::sleep(Duration::from_millis(40));
        xt.move_to(300 + 10 * i, 300);
    }
    std::thread::sleep(Duration::from_millis(100));
    xt.press(1, false);
    let out = child.wait_with_output().unwrap();
    let errors = reader.join().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "tactus view failed:\n{stdout}\n{errors}");
    // "view: F frames (...) on ADAPTER; S simulation steps, H haptic ticks, 0 resets"
    let line = stdout.lines().find(|l| l.starts_with("view: ") && l.contains(" frames")).expect("the summary line");
    let number_before = |word: &str| -> u64 {
        let i = line.find(word).unwrap_or_else(|| panic!("{word:?} in {line:?}"));
        line[..i].split_whitespace().last().unwrap().parse().unwrap()
    };
    assert!(number_before(" frames") >= 2, "{line}");
    assert!(number_before(" simulation steps") > 0, "{line}");
    assert!(number_before(" haptic ticks") > 0, "the mouse pseudo-device's haptic loop ran: {line}");
    // The drag moved the proxy sideways in the view plane: horizontally (the camera's right axis is
    // horizontal), by several centimetres, through the virtual coupling.
    let moved = stdout.lines().find(|l| l.contains("proxy \"probe\" moved")).expect("the proxy line");
    eprintln!("{line}\n{moved}");
    let (a, b) = (vec_after(moved, "from "), vec_after(moved, " to "));
    let horizontal = ((b[0] - a[0]).powi(2) + (b[2] - a[2]).powi(2)).sqrt();
    assert!(horizontal > 0.03, "the drag moved the proxy only {horizontal} m: {moved}");
    assert!((b[1] - a[1]).abs() < 0.25 * horizontal, "a horizontal drag moves it horizontally: {moved}");

    let img = image::open(&shot).expect("the screenshot is a PNG").to_rgba8();
    assert_eq!(img.dimensions(), (w, h), "the screenshot is the whole window");
    let px = |x: u32, y: u32| img.get_pixel(x, y).0;
    // The panel: a uniform dark fill on the right, with bright text on it.
    let panel_x = w - 280..w - 10;
    let mut fill = 0usize;
    let mut bright = 0usize;
    let mut total = 0usize;
    for y in (0..h).step_by(2) {
        for x in panel_x.clone().step_by(2) {
            let [r, g, b, _] = px(x, y);
            total += 1;
            if r.abs_diff(g) < 6 && g.abs_diff(b) < 6 && r < 40 {
                fill += 1;
            }
            if r > 150 && g > 150 && b > 150 {
                bright += 1;
            }
        }
    }
    assert!(fill * 10 > total * 6, "the panel is mostly its dark fill: {fill} of {total}");
    assert!(bright > 100, "the panel has text: {bright} bright samples");
    // The scene: the background colour at the top-left corner, the jelly's pink and the ground's grey
    // in the middle of the view.
    let bg = px(5, 5);
    assert!(bg[2] > bg[0] && (35..70).contains(&bg[0]), "background at the corner: {bg:?}");
    let (mut pink, mut grey) = (0usize, 0usize);
    for y in (0..h).step_by(2) {
        for x in (0..w - 320).step_by(2) {
            let [r, g, b, _] = px(x, y);
            let (r, g, b) = (r as i32, g as i32, b as i32);
            if r > g + 40 && r > b + 20 {
                pink += 1;
            }
            if (r - g).abs() < 12 && (g - b).abs() < 12 && r > 110 {
                grey += 1;
            }
        }
    }
    assert!(pink > 2000, "the jelly is drawn: {pink} pink samples");
    assert!(grey > 500, "the ground is drawn: {grey} grey samples");
}

#[test]
fn the_viewer_says_why_without_a_display() {
    let out = tactus()
        .args(["view", scene("haptic-probe.toml").to_str().unwrap(), "--exit-after", "1"])
        .env("DISPLAY", ":9999")
        .env_remove("WAYLAND_DISPLAY")
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("cannot open a window") && err.contains("tactus render"), "{err}");
}

/// The viewer's screenshot of `scene`, paused at t = 0, on `backend`; and its summary line.
fn paused_screenshot(x: &Xvfb, scene: &std::path::Path, backend: &str, (w, h): (u32, u32)) -> (image::RgbaImage, String) {
    let dir = temp_dir(&format!("view-{backend}"));
    let shot = dir.join("shot.png");
    let out = tactus()
        .args(["view", scene.to_str().unwrap(), "--size", &format!("{w}x{h}"), "--paused", "--exit-after", "4"])
        .args(["--backend", backend, "--screenshot"])
        .arg(&shot)
        .env("DISPLAY", &x.display)
        .env("XDG_RUNTIME_DIR", &dir)
        .env_remove("WAYLAND_DISPLAY")
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(out.status.success(), "tactus view --backend {backend} failed:\n{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    let img = image::open(&shot).expect("the screenshot is a PNG").to_rgba8();
    (img, stdout)
}

#[test]
fn the_gpu_viewer_draws_the_scene_from_the_backend_buffers_as_the_cpu_viewer_does() {
    // The GPU backend runs on the window's device and the window draws its buffers (docs/gpu.md): at
    // t = 0 both backends hold the same particles, so the scene part of the window is the same picture.
    let x = Xvfb::start();
    let scene = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/gpu_tank.toml");
    let size = (640, 360);
    let (gpu, line) = paused_screenshot(&x, &scene, "gpu", size);
    let (cpu, _) = paused_screenshot(&x, &scene, "cpu", size);
    assert!(line.contains(" frames"), "{line}");
    // The scene is the left 340 pixels (the panel, 300 wide, is on the right; its text differs: frame times).
    let (mut differ, mut max, mut blue) = (0, 0, 0);
    for y in 0..size.1 {
        for x in 0..330 {
            let (a, b) = (gpu.get_pixel(x, y).0, cpu.get_pixel(x, y).0);
            let d = (0..3).map(|i| a[i].abs_diff(b[i])).max().unwrap();
            max = max.max(d);
            differ += (d > 0) as u32;
            blue += (a[2] as i32 > a[0] as i32 + 40) as u32;
        }
    }
    eprintln!("scene part: {differ} pixels differ, by at most {max}/255; {blue} water-blue pixels");
    assert!(blue > 500, "the water is drawn from the GPU buffers: only {blue} water-blue pixels");
    assert!(max <= 2, "the GPU viewer's scene differs from the CPU viewer's by {max}/255 in {differ} pixels");
}

#[test]
fn the_window_draws_no_more_frames_than_max_fps_allows() {
    // A small paused scene draws fast even on lavapipe (tens of frames a second when redrawn at once);
    // paced to one frame a second, the window waits between frames: over T seconds at most T + 1 frames
    // (the first at once), and one more for a resize at the start; whatever the load (a loaded machine
    // only draws fewer).
    let x = Xvfb::start();
    let dir = temp_dir("view-max-fps");
    let out = tactus()
        .args(["view", scene("haptic-probe.toml").to_str().unwrap(), "--size", "480x300", "--paused", "--exit-after", "4"])
        .args(["--render-scale", "0.5", "--max-fps", "1"])
        .env("DISPLAY", &x.display)
        .env("XDG_RUNTIME_DIR", &dir)
        .env_remove("WAYLAND_DISPLAY")
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "tactus view failed:\n{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    // "view: F frames (...)" and "view: R frames/s over T s; paced to P fps at render scale S at the close"
    let frames: u64 = stdout.lines().find_map(|l| l.strip_prefix("view: ")?.split(" frames (").next()?.parse().ok()).expect("frames");
    let pace = stdout.lines().find(|l| l.contains(" frames/s over ")).expect("the pacing line");
    let seconds: f64 = pace.split(" over ").nth(1).and_then(|r| r.split(' ').next()).and_then(|t| t.parse().ok()).expect("seconds");
    eprintln!("{frames} frames; {pace}");
    assert!(frames >= 2, "{stdout}");
    assert!(frames as f64 <= seconds + 2.0, "{frames} frames in {seconds} s at --max-fps 1:\n{stdout}");
    // Paused, the pacing holds its start: the cap, or on a software renderer (lavapipe here) the floors
    // (the rate's is 1 fps here, --min-fps being above --max-fps; the scale's the default 0.25).
    let start = if stdout.contains(" on llvmpipe") { "paced to 1.0 fps at render scale 0.25" } else { "paced to 1.0 fps at render scale 0.50" };
    assert!(pace.contains(start), "paused: the pacing holds its start ({start}): {pace}");
    // Bad limits are refused with the options named.
    let bad = tactus().args(["view", scene("haptic-probe.toml").to_str().unwrap(), "--max-fps", "5", "--min-fps", "20"]).output().unwrap();
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(!bad.status.success() && err.contains("--min-fps") && err.contains("--max-fps"), "{err}");
}
