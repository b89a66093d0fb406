//! Property test: no input makes `parse` panic. Deterministic (xorshift), no extra crates.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::time::Instant;

use crate::parse;
use crate::tests::{example_scenes, mesh_scene, BASE, CUBE_OBJ};

struct XorShift(u64);

impl XorShift {
    fn next(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        self.0 = x;
        x
    }
    fn below(&mut self, n: usize) -> usize {
        if n == 0 {
            0
        } else {
            (self.next() % n as u64) as usize
        }
    }
    fn pick<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[self.below(items.len())]
    }
}

/// Replacements for numbers and values.
const VALUES: &[&str] = &[
    "0", "-0.0", "-1", "1e400", "-1e400", "1e39", "3.4e38", "1e-50", "nan", "+nan", "-nan", "inf", "-inf",
    "99999999999999999999", "-9223372036854775808", "0x7fffffffffffffff", "0o777", "0b101", "1_000", "0.4999999999",
    "0.5", "1", "\"str\"", "\"\"", "''", "[]", "[1, 2]", "[1, 2, 3, 4]", "[nan, 0, 0]", "[\"a\", 1, 2]", "[[1]]", "{}",
    "{ a = 1 }", "{ type = \"box\" }", "true", "false", "1979-05-27", "07:32:00", "1979-05-27T07:32:00Z", "\"fluid\"",
    "\"mesh\"", "\"sphere\"", "\"static\"", "\"\\u0000\"", "\"a\\tb\"", "\"water\"", "[\"water\"]", "1e308", "-1e-320",
];

const LINES: &[&str] = &[
    "[world]", "[world.solver]", "[world.domain]", "[output]", "[[body]]", "[body]", "[body.material]", "[body.shape]",
    "[[body.material]]", "[[world]]", "[body.shape.type]", "densty = 1", "foo = 1", "name = \"water\"", "name = \"x\"",
    "state = \"rigid\"", "state = \"static\"", "state = \"deformable\"", "shape = { type = \"mesh\", file = \".\" }",
    "shape = { type = \"mesh\", file = \"/\" }", "shape = { type = \"mesh\", file = \"cube.obj\", scale = 1e30 }",
    "shape.type = \"capsule\"", "shape.radius = 1", "shell = 0.01", "open_top = true", "probes = [\"water\", \"ball\"]",
    "young_modulus = 1e5", "poisson_ratio = 0.49", "material.density = 5", "world.spacing = 1", "body = 3",
    "domain = { min = [1, 1, 1], max = [0, 0, 0] }", "gravity = [0, 0, 0]", "rotation = [1e38, -1e38, 1e30]",
    "color = [2, 2, 2]", "spacing = 1e-30", "a.b.c.d.e = 1", "\"\" = 1", "'quoted key' = 2", "x = \"\"\"\nmulti\n\"\"\"",
    "# comment", "", "=", "[", "]]", "{", "\"", "'''", "\\", "key = value", "1 = 2", "\u{feff}", "\t\t", "\r",
];

fn mutate(rng: &mut XorShift, src: &str) -> String {
    let mut lines: Vec<String> = src.lines().map(str::to_string).collect();
    let mut s;
    let rounds = 1 + rng.below(4);
    for _ in 0..rounds {
        let n = lines.len().max(1);
        match rng.below(10) {
            // Delete a line.
            0 if !lines.is_empty() => {
                let i = rng.below(lines.len());
                lines.remove(i);
            }
            // Duplicate a line somewhere.
            1 if !lines.is_empty() => {
                let l = lines[rng.below(lines.len())].clone();
                lines.insert(rng.below(n + 1).min(lines.len()), l);
            }
            // Swap two lines.
            2 if lines.len() > 1 => {
                let (a, b) = (rng.below(lines.len()), rng.below(lines.len()));
                lines.swap(a, b);
            }
            // Insert a table header, key or junk line.
            3 => {
                let l = rng.pick(LINES).to_string();
                lines.insert(rng.below(n + 1).min(lines.len()), l);
            }
            // Replace the value of a `key = value` line, or a number inside it.
            4 | 5 if !lines.is_empty() => {
                let i = rng.below(lines.len());
                let v = *rng.pick(VALUES);
                let line = &lines[i];
                lines[i] = if let Some(eq) = line.find('=') {
                    if rng.below(2) == 0 {
                        format!("{}= {v}", &line[..eq])
                    } else {
                        replace_number(rng, line, v)
                    }
                } else {
                    replace_number(rng, line, v)
                };
            }
            // Rename a key.
            6 if !lines.is_empty() => {
                let i = rng.below(lines.len());
                if let Some(eq) = lines[i].find('=') {
                    let tail = lines[i][eq..].to_string();
                    let key = *rng.pick(&["densty", "nme", "shape.size", "material", "x.y", "body", "world", "type"]);
                    lines[i] = format!("{key} {tail}");
                }
            }
            // Random characters at a random place.
            7 => {
                s = lines.join("\n");
                let mut at = rng.below(s.len() + 1);
                while !s.is_char_boundary(at) {
                    at -= 1;
                }
                let junk: String = (0..1 + rng.below(6)).map(|_| random_char(rng)).collect();
                s.insert_str(at, &junk);
                lines = s.lines().map(str::to_string).collect();
            }
            // Truncate.
            8 => {
                s = lines.join("\n");
                let mut at = rng.below(s.len() + 1);
                while !s.is_char_boundary(at) {
                    at -= 1;
                }
                s.truncate(at);
                return s;
            }
            // Delete a random range of characters.
            _ => {
                s = lines.join("\n");
                let mut a = rng.below(s.len() + 1);
                while !s.is_char_boundary(a) {
                    a -= 1;
                }
                let mut b = (a + rng.below(20)).min(s.len());
                while !s.is_char_boundary(b) {
                    b += 1;
                }
                s.replace_range(a..b, "");
                lines = s.lines().map(str::to_string).collect();
            }
        }
    }
    let mut out = lines.join(if rng.below(8) == 0 { "\r\n" } else { "\n" });
    if rng.below(2) == 0 {
        out.push('\n');
    }
    out
}

/// Replaces one number-looking run of characters in `line` by `v`.
fn replace_number(rng: &mut XorShift, line: &str, v: &str) -> String {
    let starts: Vec<usize> = line
        .char_indices()
        .filter(|&(i, c)| {
            (c.is_ascii_digit() || c == '-') && line[..i].chars().last().is_none_or(|p| !p.is_ascii_alphanumeric() && p != '.')
        })
        .map(|(i, _)| i)
        .collect();
    if starts.is_empty() {
        return line.to_string();
    }
    let a = *rng.pick(&starts);
    let b = line[a..]
        .char_indices()
        .skip(1)
        .find(|&(_, c)| !(c.is_ascii_alphanumeric() || c == '.' || c == '_' || c == '+' || c == '-'))
        .map_or(line.len(), |(i, _)| a + i);
    format!("{}{v}{}", &line[..a], &line[b..])
}

fn random_char(rng: &mut XorShift) -> char {
    match rng.below(6) {
        0 => *rng.pick(&['[', ']', '{', '}', '=', '"', '\'', ',', '.', '#', '\n', '\\']),
        1 => char::from_u32(rng.below(0x20) as u32).unwrap_or('\0'),
        2 => *rng.pick(&['é', 'ß', '³', '·', '≥', '😀', '\u{feff}', '\u{2028}', '\u{7f}']),
        3 => char::from_u32(rng.below(0x11_0000) as u32).unwrap_or('x'),
        _ => (b' ' + rng.below(95) as u8) as char,
    }
}

/// Mostly TOML-looking random documents.
fn random_document(rng: &mut XorShift) -> String {
    let mut s = String::new();
    for _ in 0..rng.below(30) {
        match rng.below(4) {
            0 => s.push_str(rng.pick::<&str>(LINES)),
            1 => {
                let key = *rng.pick(&[
                    "spacing", "dt", "name", "state", "shape", "radius", "size", "density", "probes", "world", "body",
                    "type", "file", "position", "color", "shell", "open_top", "material", "x",
                ]);
                s.push_str(&format!("{key} = {}", rng.pick(VALUES)));
            }
            2 => {
                for _ in 0..rng.below(20) {
                    s.push(random_char(rng));
                }
            }
            _ => s.push_str(rng.pick::<&str>(VALUES)),
        }
        s.push('\n');
    }
    s
}

#[test]
fn no_input_panics() {
    let start = Instant::now();
    let dir = std::env::temp_dir().join(format!("tactus-scene-{}-fuzz", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("cube.obj"), CUBE_OBJ).unwrap();
    let scene_path: PathBuf = dir.join("scene.toml");

    let mut seeds: Vec<String> = example_scenes().into_iter().map(|(_, text)| text).collect();
    seeds.push(BASE.to_string());
    seeds.push(mesh_scene("cube.obj", ", scale = 0.1"));
    seeds.push(mesh_scene("missing.obj", ""));
    seeds.extend(crate::tests::doc_toml_blocks());

    let mut rng = XorShift(0x9E37_79B9_7F4A_7C15);
    let (mut oks, mut errs, mut total) = (0usize, 0usize, 0usize);
    let mut panicked: Vec<String> = Vec::new();
    let mut run = |input: String, path: &Path| {
        total += 1;
        match catch_unwind(AssertUnwindSafe(|| parse(&input, path).map(|_| ()))) {
            Ok(Ok(())) => oks += 1,
            Ok(Err(e)) => {
                // Every error has a place in the file and a non-empty message.
                assert!(e.line.is_some() && e.column.is_some() && !e.message.is_empty(), "{e:?}\n{input}");
                let _ = e.to_string();
                errs += 1;
            }
            Err(_) => panicked.push(input),
        }
    };
    for seed in &seeds {
        run(seed.clone(), &scene_path);
    }
    for i in 0..40_000 {
        let seed = &seeds[i % seeds.len()];
        let input = mutate(&mut rng, seed);
        run(input, &scene_path);
    }
    for _ in 0..10_000 {
        let input = random_document(&mut rng);
        run(input, &scene_path);
    }
    // Odd paths for messages and mesh resolution.
    for p in ["", "/", ".", "no-parent.toml", "../x/y.toml"] {
        run(mesh_scene("cube.obj", ""), Path::new(p));
        run(BASE.to_string(), Path::new(p));
    }
    let _ = std::fs::remove_dir_all(&dir);

    eprintln!("fuzz: {total} inputs, {oks} ok, {errs} errors, {} panics, {:.2?}", panicked.len(), start.elapsed());
    if let Some(first) = panicked.first() {
        panic!("{} inputs made parse panic; the first:\n-----\n{first}\n-----", panicked.len());
    }
    assert!(total >= 10_000);
    assert!(oks > 100, "mutations should keep some scenes valid ({oks} ok)");
}
