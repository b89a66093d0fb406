//! Proof that a refactor changed nothing: the SHA-256 of every output of `tactus run` for each scene in
//! `scenes/` (0.1 simulated seconds) and of `tactus validate sphere-drop --spacing 0.05` must equal the
//! hashes recorded in `tests/fixtures/output_hashes.txt`.
//!
//! Timings are excluded: `summary.json` is hashed after removing its wall-clock fields
//! (`wall_time_s`, `steps_per_second`, `real_time_factor`, `threads`) and `backend` (which names the
//! GPU adapter on `--backend gpu`), and PNG plots are not hashed
//! (their pixels depend on the font rasteriser, not on the physics; their data is the hashed CSV).
//! The outputs do not depend on the number of threads (checked with `RAYON_NUM_THREADS=1`).
//!
//! A change that alters the physics *on purpose* regenerates the file in the same commit and says so:
//! `TACTUS_UPDATE_HASHES=1 cargo test --release -p tactus --test output_hashes`.

mod common;
use common::{tactus, temp_dir};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Simulated seconds per scene: long enough for several steps, frames and haptic ticks.
const DURATION: &str = "0.1";
/// Keys of `summary.json` that measure or name the machine, not the simulation (`backend` names the GPU
/// adapter on `--backend gpu`; these runs are all on the CPU, and `run_command.rs` checks the field).
const TIMING_KEYS: [&str; 5] = ["wall_time_s", "steps_per_second", "real_time_factor", "threads", "backend"];

fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").canonicalize().unwrap()
}

fn fixture() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/output_hashes.txt")
}

/// Every file below `dir`, relative to it, sorted.
fn files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push(p.strip_prefix(dir).unwrap().to_path_buf());
            }
        }
    }
    out.sort();
    out
}

/// The bytes that are hashed for one output file, or `None` for files that are not compared.
fn hashed_bytes(path: &Path) -> Option<Vec<u8>> {
    let name = path.file_name().unwrap().to_string_lossy();
    if name.ends_with(".png") {
        return None;
    }
    let bytes = std::fs::read(path).unwrap();
    if name == "summary.json" {
        let mut v: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
        let obj = v.as_object_mut().expect("summary.json is an object");
        for k in TIMING_KEYS {
            obj.remove(k);
        }
        return Some(serde_json::to_vec_pretty(&v).unwrap());
    }
    Some(bytes)
}

/// Run every case and hash its outputs: `case/relative/path` → hex SHA-256.
fn current_hashes() -> BTreeMap<String, String> {
    let root = repo_root();
    let tmp = temp_dir("hashes");
    let mut cases: Vec<(String, Vec<String>)> = Vec::new();
    let mut scenes: Vec<PathBuf> = std::fs::read_dir(root.join("scenes"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    scenes.sort();
    for s in &scenes {
        let name = s.file_stem().unwrap().to_string_lossy().to_string();
        let out = tmp.join(&name);
        let args = vec![
            "run".to_string(),
            // Relative to the repository root (the working directory below): `summary.json` records the
            // scene path as given, and an absolute one would differ between checkouts.
            format!("scenes/{}", s.file_name().unwrap().to_string_lossy()),
            "--duration".into(),
            DURATION.into(),
            "--out".into(),
            out.to_string_lossy().to_string(),
            "--quiet".into(),
        ];
        cases.push((name, args));
    }
    let out = tmp.join("validate-sphere-drop");
    cases.push((
        "validate-sphere-drop".into(),
        vec!["validate".into(), "sphere-drop".into(), "--spacing".into(), "0.05".into(), "--out".into(), out.to_string_lossy().to_string()],
    ));

    let mut hashes = BTreeMap::new();
    for (name, args) in cases {
        let st = tactus().current_dir(&root).args(&args).output().unwrap();
        assert!(st.status.success(), "tactus {} failed:\n{}", args.join(" "), String::from_utf8_lossy(&st.stderr));
        let dir = tmp.join(&name);
        let list = files(&dir);
        assert!(!list.is_empty(), "tactus {} wrote nothing", args.join(" "));
        for f in list {
            if let Some(bytes) = hashed_bytes(&dir.join(&f)) {
                hashes.insert(format!("{name}/{}", f.to_string_lossy()), hex(&sha256(&bytes)));
            }
        }
    }
    let _ = std::fs::remove_dir_all(&tmp);
    hashes
}

#[test]
fn outputs_are_bit_identical_to_the_recorded_hashes() {
    let now = current_hashes();
    let path = fixture();
    if std::env::var_os("TACTUS_UPDATE_HASHES").is_some() {
        let mut text = String::from("# SHA-256 of every output: see tests/output_hashes.rs. Regenerate only for a change of physics made on purpose.\n");
        for (k, v) in &now {
            text.push_str(&format!("{v}  {k}\n"));
        }
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, text).unwrap();
        return;
    }
    let recorded: BTreeMap<String, String> = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(|l| {
            let (h, k) = l.split_once("  ").expect("line is `HASH  case/file`");
            (k.to_string(), h.to_string())
        })
        .collect();
    let mut diffs = Vec::new();
    for (k, h) in &recorded {
        match now.get(k) {
            None => diffs.push(format!("missing output {k}")),
            Some(n) if n != h => diffs.push(format!("changed output {k}")),
            _ => {}
        }
    }
    for k in now.keys().filter(|k| !recorded.contains_key(*k)) {
        diffs.push(format!("new output {k}"));
    }
    assert!(diffs.is_empty(), "outputs differ from {}:\n  {}", path.display(), diffs.join("\n  "));
}

#[test]
fn sha256_matches_the_standard_test_vectors() {
    assert_eq!(hex(&sha256(b"")), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
    assert_eq!(hex(&sha256(b"abc")), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
    assert_eq!(
        hex(&sha256(b"abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq")),
        "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1"
    );
}

fn hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}

/// SHA-256 (FIPS 180-4), small and dependency-free; checked against the standard vectors above.
fn sha256(data: &[u8]) -> [u8; 32] {
    const K: [u32; 64] = [
        0x428a2f98, 0x71374491, 0xb5c0fbcf, 0xe9b5dba5, 0x3956c25b, 0x59f111f1, 0x923f82a4, 0xab1c5ed5, 0xd807aa98, 0x12835b01,
        0x243185be, 0x550c7dc3, 0x72be5d74, 0x80deb1fe, 0x9bdc06a7, 0xc19bf174, 0xe49b69c1, 0xefbe4786, 0x0fc19dc6, 0x240ca1cc,
        0x2de92c6f, 0x4a7484aa, 0x5cb0a9dc, 0x76f988da, 0x983e5152, 0xa831c66d, 0xb00327c8, 0xbf597fc7, 0xc6e00bf3, 0xd5a79147,
        0x06ca6351, 0x14292967, 0x27b70a85, 0x2e1b2138, 0x4d2c6dfc, 0x53380d13, 0x650a7354, 0x766a0abb, 0x81c2c92e, 0x92722c85,
        0xa2bfe8a1, 0xa81a664b, 0xc24b8b70, 0xc76c51a3, 0xd192e819, 0xd6990624, 0xf40e3585, 0x106aa070, 0x19a4c116, 0x1e376c08,
        0x2748774c, 0x34b0bcb5, 0x391c0cb3, 0x4ed8aa4a, 0x5b9cca4f, 0x682e6ff3, 0x748f82ee, 0x78a5636f, 0x84c87814, 0x8cc70208,
        0x90befffa, 0xa4506ceb, 0xbef9a3f7, 0xc67178f2,
    ];
    let mut h: [u32; 8] = [0x6a09e667, 0xbb67ae85, 0x3c6ef372, 0xa54ff53a, 0x510e527f, 0x9b05688c, 0x1f83d9ab, 0x5be0cd19];
    let mut msg = data.to_vec();
    let bits = (data.len() as u64).wrapping_mul(8);
    msg.push(0x80);
    while msg.len() % 64 != 56 {
        msg.push(0);
    }
    msg.extend_from_slice(&bits.to_be_bytes());
    for block in msg.chunks_exact(64) {
        let mut w = [0u32; 64];
        for (i, c) in block.chunks_exact(4).enumerate() {
            w[i] = u32::from_be_bytes([c[0], c[1], c[2], c[3]]);
        }
        for i in 16..64 {
            let s0 = w[i - 15].rotate_right(7) ^ w[i - 15].rotate_right(18) ^ (w[i - 15] >> 3);
            let s1 = w[i - 2].rotate_right(17) ^ w[i - 2].rotate_right(19) ^ (w[i - 2] >> 10);
            w[i] = w[i - 16].wrapping_add(s0).wrapping_add(w[i - 7]).wrapping_add(s1);
        }
        let [mut a, mut b, mut c, mut d, mut e, mut f, mut g, mut hh] = h;
        for i in 0..64 {
            let s1 = e.rotate_right(6) ^ e.rotate_right(11) ^ e.rotate_right(25);
            let ch = (e & f) ^ (!e & g);
            let t1 = hh.wrapping_add(s1).wrapping_add(ch).wrapping_add(K[i]).wrapping_add(w[i]);
            let s0 = a.rotate_right(2) ^ a.rotate_right(13) ^ a.rotate_right(22);
            let maj = (a & b) ^ (a & c) ^ (b & c);
            let t2 = s0.wrapping_add(maj);
            hh = g;
            g = f;
            f = e;
            e = d.wrapping_add(t1);
            d = c;
            c = b;
            b = a;
            a = t1.wrapping_add(t2);
        }
        for (x, y) in h.iter_mut().zip([a, b, c, d, e, f, g, hh]) {
            *x = x.wrapping_add(y);
        }
    }
    let mut out = [0u8; 32];
    for (i, x) in h.iter().enumerate() {
        out[i * 4..i * 4 + 4].copy_from_slice(&x.to_be_bytes());
    }
    out
}
