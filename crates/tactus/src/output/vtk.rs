//! VTK XML writers for ParaView: one `.vtu` (UnstructuredGrid) file per frame
//! and a `.pvd` collection that lists the frames with their times.
//!
//! The `.vtu` files use binary *appended raw* encoding (`header_type="UInt64"`,
//! little endian): every array is stored as an 8-byte little-endian byte count
//! followed by its raw little-endian values, after a single `_` marker inside
//! `<AppendedData encoding="raw">`. Each array's `offset` attribute is the
//! position of its byte count relative to the byte after the `_`.
//!
//! Nothing non-finite is ever written: every value is checked before the file
//! is created, and files are written to `<path>.tmp` and renamed into place,
//! so a failed write leaves no partial file behind.

use std::ffi::OsString;
use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

use glam::Vec3;

/// One snapshot of the particle state, borrowed from the simulation.
///
/// All slices must have the same length (the particle count).
#[derive(Clone, Copy, Debug)]
pub struct ParticleFrame<'a> {
    /// Simulated time of the frame (written as FieldData `TIME`).
    pub time: f64,
    pub positions: &'a [Vec3],
    pub velocity: &'a [Vec3],
    pub density: &'a [f32],
    pub pressure: &'a [f32],
    /// Body index of each particle (written as `body_id`, Int32).
    pub body: &'a [u32],
    /// Stable particle id, the same particle across frames (written as `particle_id`, UInt32); fluid
    /// particles change index when they are re-sorted, their id does not.
    pub id: &'a [u32],
    /// Per-particle state flags (written as `state`, UInt8).
    pub state: &'a [u8],
}

/// VTK cell type id of a single-point cell.
const VTK_VERTEX: u8 = 1;

/// Write `frame` as a VTK XML UnstructuredGrid file at `path`.
///
/// Errors: `InvalidInput` if the slices have different lengths; `InvalidData`
/// (naming the array and index) if any value is NaN or infinite, or a body id
/// does not fit an Int32. On error no file is left at `path` (nor at the
/// temporary `<path>.tmp`).
pub fn write_vtu(path: &Path, frame: &ParticleFrame) -> io::Result<()> {
    validate(frame)?;
    let n = frame.positions.len();
    // Connectivity / offsets: Int32 is enough (and half the size) unless the
    // particle count does not fit it.
    let wide_ids = n > i32::MAX as usize;
    let id_type = if wide_ids { "Int64" } else { "Int32" };
    let id_size = if wide_ids { 8 } else { 4 };

    // Payload sizes in bytes, in the order the arrays are appended.
    let sizes: [usize; 11] = [
        8,           // TIME
        n * 12,      // velocity
        n * 4,       // density
        n * 4,       // pressure
        n * 4,       // body_id
        n,           // state
        n * 4,       // particle_id
        n * 12,      // Points
        n * id_size, // connectivity
        n * id_size, // offsets
        n,           // types
    ];
    let mut offsets = [0u64; 11];
    let mut acc = 0u64;
    for (o, s) in offsets.iter_mut().zip(sizes) {
        *o = acc;
        acc += 8 + s as u64;
    }

    let header = format!(
        r#"<?xml version="1.0"?>
<VTKFile type="UnstructuredGrid" version="1.0" byte_order="LittleEndian" header_type="UInt64">
  <UnstructuredGrid>
    <FieldData>
      <DataArray type="Float64" Name="TIME" NumberOfTuples="1" format="appended" offset="{o0}"/>
    </FieldData>
    <Piece NumberOfPoints="{n}" NumberOfCells="{n}">
      <PointData Scalars="density" Vectors="velocity">
        <DataArray type="Float32" Name="velocity" NumberOfComponents="3" format="appended" offset="{o1}"/>
        <DataArray type="Float32" Name="density" format="appended" offset="{o2}"/>
        <DataArray type="Float32" Name="pressure" format="appended" offset="{o3}"/>
        <DataArray type="Int32" Name="body_id" format="appended" offset="{o4}"/>
        <DataArray type="UInt8" Name="state" format="appended" offset="{o5}"/>
        <DataArray type="UInt32" Name="particle_id" format="appended" offset="{o6}"/>
      </PointData>
      <Points>
        <DataArray type="Float32" Name="Points" NumberOfComponents="3" format="appended" offset="{o7}"/>
      </Points>
      <Cells>
        <DataArray type="{id_type}" Name="connectivity" format="appended" offset="{o8}"/>
        <DataArray type="{id_type}" Name="offsets" format="appended" offset="{o9}"/>
        <DataArray type="UInt8" Name="types" format="appended" offset="{o10}"/>
      </Cells>
    </Piece>
  </UnstructuredGrid>
  <AppendedData encoding="raw">
   _"#,
        o0 = offsets[0],
        o1 = offsets[1],
        o2 = offsets[2],
        o3 = offsets[3],
        o4 = offsets[4],
        o5 = offsets[5],
        o6 = offsets[6],
        o7 = offsets[7],
        o8 = offsets[8],
        o9 = offsets[9],
        o10 = offsets[10],
    );

    write_atomically(path, |w| {
        w.write_all(header.as_bytes())?;

        block_len(w, sizes[0])?;
        w.write_all(&frame.time.to_le_bytes())?;

        block_len(w, sizes[1])?;
        write_vec3s(w, frame.velocity)?;

        block_len(w, sizes[2])?;
        write_f32s(w, frame.density)?;

        block_len(w, sizes[3])?;
        write_f32s(w, frame.pressure)?;

        block_len(w, sizes[4])?;
        for &b in frame.body {
            // Range checked in `validate`.
            w.write_all(&(b as i32).to_le_bytes())?;
        }

        block_len(w, sizes[5])?;
        w.write_all(frame.state)?;

        block_len(w, sizes[6])?;
        for &id in frame.id {
            w.write_all(&id.to_le_bytes())?;
        }

        block_len(w, sizes[7])?;
        write_vec3s(w, frame.positions)?;

        block_len(w, sizes[8])?;
        write_ids(w, (0..n).map(|i| i as u64), wide_ids)?;

        block_len(w, sizes[9])?;
        write_ids(w, (1..=n).map(|i| i as u64), wide_ids)?;

        block_len(w, sizes[10])?;
        for _ in 0..n {
            w.write_all(&[VTK_VERTEX])?;
        }

        w.write_all(b"\n  </AppendedData>\n</VTKFile>\n")
    })
}

/// Write a ParaView collection (`.pvd`) listing `entries` as
/// `(timestep, file name)`. File names are written as given (normally
/// relative to the directory of the `.pvd` file) and XML-escaped.
///
/// Errors: `InvalidData` if a timestep is not finite. Written atomically
/// like [`write_vtu`].
pub fn write_pvd(path: &Path, entries: &[(f64, String)]) -> io::Result<()> {
    for (i, (t, _)) in entries.iter().enumerate() {
        if !t.is_finite() {
            return Err(invalid(format!(
                "pvd timestep at index {i} is not finite ({t})"
            )));
        }
    }
    write_atomically(path, |w| {
        w.write_all(
            b"<?xml version=\"1.0\"?>\n\
              <VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n  <Collection>\n",
        )?;
        for (t, file) in entries {
            writeln!(
                w,
                "    <DataSet timestep=\"{t}\" group=\"\" part=\"0\" file=\"{}\"/>",
                xml_escape(file)
            )?;
        }
        w.write_all(b"  </Collection>\n</VTKFile>\n")
    })
}

fn invalid(msg: String) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidData, msg)
}

fn validate(frame: &ParticleFrame) -> io::Result<()> {
    let n = frame.positions.len();
    let lens = [
        ("velocity", frame.velocity.len()),
        ("density", frame.density.len()),
        ("pressure", frame.pressure.len()),
        ("body", frame.body.len()),
        ("state", frame.state.len()),
        ("particle_id", frame.id.len()),
    ];
    for (name, len) in lens {
        if len != n {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                format!("vtu array '{name}' has {len} entries but there are {n} positions"),
            ));
        }
    }
    if !frame.time.is_finite() {
        return Err(invalid(format!(
            "vtu frame time is not finite ({})",
            frame.time
        )));
    }
    check_vec3s("positions", frame.positions)?;
    check_vec3s("velocity", frame.velocity)?;
    check_f32s("density", frame.density)?;
    check_f32s("pressure", frame.pressure)?;
    if let Some(i) = frame.body.iter().position(|&b| b > i32::MAX as u32) {
        return Err(invalid(format!(
            "vtu array 'body' index {i}: body id {} does not fit Int32",
            frame.body[i]
        )));
    }
    Ok(())
}

fn check_vec3s(name: &str, v: &[Vec3]) -> io::Result<()> {
    match v.iter().position(|p| !p.is_finite()) {
        None => Ok(()),
        Some(i) => Err(invalid(format!(
            "vtu array '{name}' index {i}: non-finite value {:?}",
            v[i]
        ))),
    }
}

fn check_f32s(name: &str, v: &[f32]) -> io::Result<()> {
    match v.iter().position(|x| !x.is_finite()) {
        None => Ok(()),
        Some(i) => Err(invalid(format!(
            "vtu array '{name}' index {i}: non-finite value {}",
            v[i]
        ))),
    }
}

fn block_len(w: &mut impl Write, bytes: usize) -> io::Result<()> {
    w.write_all(&(bytes as u64).to_le_bytes())
}

fn write_vec3s(w: &mut impl Write, v: &[Vec3]) -> io::Result<()> {
    for p in v {
        w.write_all(&p.x.to_le_bytes())?;
        w.write_all(&p.y.to_le_bytes())?;
        w.write_all(&p.z.to_le_bytes())?;
    }
    Ok(())
}

fn write_f32s(w: &mut impl Write, v: &[f32]) -> io::Result<()> {
    for x in v {
        w.write_all(&x.to_le_bytes())?;
    }
    Ok(())
}

fn write_ids(w: &mut impl Write, ids: impl Iterator<Item = u64>, wide: bool) -> io::Result<()> {
    for id in ids {
        if wide {
            w.write_all(&(id as i64).to_le_bytes())?;
        } else {
            w.write_all(&(id as i32).to_le_bytes())?;
        }
    }
    Ok(())
}

fn xml_escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            c => out.push(c),
        }
    }
    out
}

/// `<path>.tmp` (the suffix is appended to the full file name).
pub(crate) fn tmp_path(path: &Path) -> PathBuf {
    let mut s: OsString = path.as_os_str().to_owned();
    s.push(".tmp");
    PathBuf::from(s)
}

/// Write through a `BufWriter` to `<path>.tmp`, then rename to `path`.
/// On any error the temporary file is removed.
pub(crate) fn write_atomically(
    path: &Path,
    body: impl FnOnce(&mut BufWriter<File>) -> io::Result<()>,
) -> io::Result<()> {
    let tmp = tmp_path(path);
    let result = (|| {
        let mut w = BufWriter::with_capacity(1 << 20, File::create(&tmp)?);
        body(&mut w)?;
        let file = w.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()?;
        drop(file);
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashMap;

    fn test_dir(name: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("tactus-vtk-test-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    fn attr<'a>(tag: &'a str, name: &str) -> Option<&'a str> {
        let key = format!(" {name}=\"");
        let start = tag.find(&key)? + key.len();
        let len = tag[start..].find('"')?;
        Some(&tag[start..start + len])
    }

    /// Parsed appended arrays: Name -> (type, components, raw payload bytes).
    struct Parsed {
        header: String,
        arrays: HashMap<String, (String, usize, Vec<u8>)>,
    }

    /// Minimal reader for what `write_vtu` produces: XML header, then raw
    /// appended blocks located through each DataArray's `offset`.
    fn parse_vtu(bytes: &[u8]) -> Parsed {
        let marker = b"<AppendedData encoding=\"raw\">";
        let m = bytes
            .windows(marker.len())
            .position(|w| w == marker)
            .expect("AppendedData element");
        let underscore = m
            + marker.len()
            + bytes[m + marker.len()..]
                .iter()
                .position(|&b| b == b'_')
                .expect("'_' marker");
        let header = std::str::from_utf8(&bytes[..m]).unwrap().to_string();
        assert!(header.contains("header_type=\"UInt64\""));
        assert!(header.contains("byte_order=\"LittleEndian\""));
        let data = &bytes[underscore + 1..];
        let mut arrays = HashMap::new();
        let mut rest = header.as_str();
        let mut end_of_blocks = 0usize;
        while let Some(p) = rest.find("<DataArray") {
            let tag_end = rest[p..].find("/>").unwrap() + p;
            let tag = &rest[p..tag_end];
            assert_eq!(attr(tag, "format"), Some("appended"));
            let name = attr(tag, "Name").unwrap().to_string();
            let ty = attr(tag, "type").unwrap().to_string();
            let comps: usize = attr(tag, "NumberOfComponents")
                .map(|c| c.parse().unwrap())
                .unwrap_or(1);
            let off: usize = attr(tag, "offset").unwrap().parse().unwrap();
            let len = u64::from_le_bytes(data[off..off + 8].try_into().unwrap()) as usize;
            let payload = data[off + 8..off + 8 + len].to_vec();
            // Blocks follow document order and tile the appended data.
            assert_eq!(off, end_of_blocks, "offset of {name}");
            end_of_blocks = off + 8 + len;
            arrays.insert(name, (ty, comps, payload));
            rest = &rest[tag_end..];
        }
        let tail = std::str::from_utf8(&data[end_of_blocks..]).unwrap();
        assert_eq!(tail, "\n  </AppendedData>\n</VTKFile>\n");
        Parsed { header, arrays }
    }

    fn f32s(b: &[u8]) -> Vec<f32> {
        b.chunks_exact(4)
            .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
            .collect()
    }
    fn i32s(b: &[u8]) -> Vec<i32> {
        b.chunks_exact(4)
            .map(|c| i32::from_le_bytes(c.try_into().unwrap()))
            .collect()
    }

    type Columns = (Vec<Vec3>, Vec<Vec3>, Vec<f32>, Vec<f32>, Vec<u32>, Vec<u8>);

    fn sample() -> Columns {
        let pos = vec![
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(0.1, -0.25, 1.0e-7),
            Vec3::new(1.0e6, 3.5, -2.0),
            Vec3::new(f32::MIN_POSITIVE, -0.0, std::f32::consts::PI),
        ];
        let vel = vec![
            Vec3::new(1.0, 2.0, 3.0),
            Vec3::new(-0.3, 0.0, 0.7),
            Vec3::ZERO,
            Vec3::new(f32::MAX, -1.0e-30, 42.0),
        ];
        let rho = vec![1000.0, 999.5, 1001.25, 0.123_456_79];
        let p = vec![0.0, -12.5, 1.0e5, 7.0];
        let body = vec![0, 1, 2, 0x7fff_ffff];
        let state = vec![0, 1, 255, 3];
        (pos, vel, rho, p, body, state)
    }

    #[test]
    fn vtu_round_trips_exactly() {
        let dir = test_dir("roundtrip");
        let (pos, vel, rho, p, body, state) = sample();
        let frame = ParticleFrame {
            time: 0.1 + 0.2,
            positions: &pos,
            velocity: &vel,
            density: &rho,
            pressure: &p,
            body: &body,
            state: &state,
            id: &[7, 0, u32::MAX, 3],
        };
        let path = dir.join("frame_0001.vtu");
        write_vtu(&path, &frame).unwrap();
        assert!(!tmp_path(&path).exists());

        let bytes = std::fs::read(&path).unwrap();
        let parsed = parse_vtu(&bytes);
        assert!(parsed.header.contains("type=\"UnstructuredGrid\""));
        assert!(parsed
            .header
            .contains("<Piece NumberOfPoints=\"4\" NumberOfCells=\"4\">"));
        let a = &parsed.arrays;
        assert_eq!(a.len(), 11);

        let (ty, c, d) = &a["TIME"];
        assert_eq!((ty.as_str(), *c), ("Float64", 1));
        assert_eq!(f64::from_le_bytes(d[..].try_into().unwrap()), 0.1 + 0.2);

        for (name, want) in [("Points", &pos), ("velocity", &vel)] {
            let (ty, c, d) = &a[name];
            assert_eq!((ty.as_str(), *c), ("Float32", 3), "{name}");
            let got = f32s(d);
            let want: Vec<f32> = want.iter().flat_map(|v| v.to_array()).collect();
            assert_eq!(
                got.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
                want.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
                "{name}"
            );
        }
        for (name, want) in [("density", &rho), ("pressure", &p)] {
            let (ty, c, d) = &a[name];
            assert_eq!((ty.as_str(), *c), ("Float32", 1), "{name}");
            assert_eq!(&f32s(d), want, "{name}");
        }
        let (ty, _, d) = &a["body_id"];
        assert_eq!(ty, "Int32");
        assert_eq!(i32s(d), body.iter().map(|&b| b as i32).collect::<Vec<_>>());
        let (ty, _, d) = &a["state"];
        assert_eq!(ty, "UInt8");
        assert_eq!(d, &state);
        let (ty, _, d) = &a["particle_id"];
        assert_eq!(ty, "UInt32");
        assert_eq!(i32s(d).iter().map(|&x| x as u32).collect::<Vec<_>>(), vec![7, 0, u32::MAX, 3]);
        let (ty, _, d) = &a["connectivity"];
        assert_eq!(ty, "Int32");
        assert_eq!(i32s(d), vec![0, 1, 2, 3]);
        let (_, _, d) = &a["offsets"];
        assert_eq!(i32s(d), vec![1, 2, 3, 4]);
        let (ty, _, d) = &a["types"];
        assert_eq!(ty, "UInt8");
        assert_eq!(d, &vec![VTK_VERTEX; 4]);

        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn empty_frame_is_valid() {
        let dir = test_dir("empty");
        let frame = ParticleFrame {
            time: 0.0,
            positions: &[],
            velocity: &[],
            density: &[],
            pressure: &[],
            body: &[],
            state: &[],
            id: &[],
        };
        let path = dir.join("empty.vtu");
        write_vtu(&path, &frame).unwrap();
        let parsed = parse_vtu(&std::fs::read(&path).unwrap());
        assert!(parsed.arrays["Points"].2.is_empty());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn non_finite_values_are_refused_without_leaving_files() {
        let dir = test_dir("nan");
        let (pos, vel, rho, p, body, state) = sample();
        let path = dir.join("bad.vtu");

        let mut bad_rho = rho.clone();
        bad_rho[2] = f32::NAN;
        let frame = ParticleFrame {
            time: 1.0,
            positions: &pos,
            velocity: &vel,
            density: &bad_rho,
            pressure: &p,
            body: &body,
            state: &state,
            id: &[0, 1, 2, 3],
        };
        let err = write_vtu(&path, &frame).unwrap_err();
        assert_eq!(err.kind(), io::ErrorKind::InvalidData);
        let msg = err.to_string();
        assert!(msg.contains("density") && msg.contains("index 2"), "{msg}");

        let mut bad_vel = vel.clone();
        bad_vel[3].y = f32::INFINITY;
        let err = write_vtu(
            &path,
            &ParticleFrame {
                velocity: &bad_vel,
                ..frame_of(&pos, &vel, &rho, &p, &body, &state)
            },
        )
        .unwrap_err();
        let msg = err.to_string();
        assert!(msg.contains("velocity") && msg.contains("index 3"), "{msg}");

        let mut bad_pos = pos.clone();
        bad_pos[1].z = f32::NEG_INFINITY;
        let err = write_vtu(
            &path,
            &ParticleFrame {
                positions: &bad_pos,
                ..frame_of(&pos, &vel, &rho, &p, &body, &state)
            },
        )
        .unwrap_err();
        assert!(err.to_string().contains("positions"), "{err}");

        let mut bad_p = p.clone();
        bad_p[0] = f32::NAN;
        let err = write_vtu(
            &path,
            &ParticleFrame {
                pressure: &bad_p,
                ..frame_of(&pos, &vel, &rho, &p, &body, &state)
            },
        )
        .unwrap_err();
        assert!(err.to_string().contains("pressure") && err.to_string().contains("index 0"));

        let err = write_vtu(
            &path,
            &ParticleFrame {
                time: f64::NAN,
                ..frame_of(&pos, &vel, &rho, &p, &body, &state)
            },
        )
        .unwrap_err();
        assert!(err.to_string().contains("time"), "{err}");

        let bad_body = vec![0, 0, u32::MAX, 0];
        let err = write_vtu(
            &path,
            &ParticleFrame {
                body: &bad_body,
                ..frame_of(&pos, &vel, &rho, &p, &body, &state)
            },
        )
        .unwrap_err();
        assert!(err.to_string().contains("body") && err.to_string().contains("index 2"));

        let err = write_vtu(
            &path,
            &ParticleFrame {
                state: &state[..2],
                ..frame_of(&pos, &vel, &rho, &p, &body, &state)
            },
        )
        .unwrap_err();
        assert_eq!(err.kind(), io::ErrorKind::InvalidInput);

        assert!(!path.exists());
        assert!(!tmp_path(&path).exists());
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0);

        // A refused frame does not clobber an earlier good file either.
        write_vtu(&path, &frame_of(&pos, &vel, &rho, &p, &body, &state)).unwrap();
        let good = std::fs::read(&path).unwrap();
        assert!(write_vtu(&path, &frame).is_err());
        assert_eq!(std::fs::read(&path).unwrap(), good);
        assert!(!tmp_path(&path).exists());

        let _ = std::fs::remove_dir_all(&dir);
    }

    fn frame_of<'a>(
        pos: &'a [Vec3],
        vel: &'a [Vec3],
        rho: &'a [f32],
        p: &'a [f32],
        body: &'a [u32],
        state: &'a [u8],
    ) -> ParticleFrame<'a> {
        ParticleFrame {
            time: 2.5,
            positions: pos,
            velocity: vel,
            density: rho,
            pressure: p,
            body,
            state,
            id: &[0, 1, 2, 3],
        }
    }

    #[test]
    fn pvd_lists_frames() {
        let dir = test_dir("pvd");
        let path = dir.join("series.pvd");
        let entries = vec![
            (0.0, "frame_0000.vtu".to_string()),
            (0.1 + 0.2, "frame_0001.vtu".to_string()),
            (1.0e-7, "a&b\"<c>.vtu".to_string()),
        ];
        write_pvd(&path, &entries).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(text.starts_with("<?xml"));
        assert!(text.contains("type=\"Collection\""));
        let sets: Vec<&str> = text.lines().filter(|l| l.contains("<DataSet")).collect();
        assert_eq!(sets.len(), 3);
        for (line, (t, _)) in sets.iter().zip(&entries) {
            let ts: f64 = attr(line, "timestep").unwrap().parse().unwrap();
            assert_eq!(ts, *t);
        }
        assert_eq!(attr(sets[0], "file"), Some("frame_0000.vtu"));
        assert_eq!(attr(sets[2], "file"), Some("a&amp;b&quot;&lt;c&gt;.vtu"));
        assert!(text.trim_end().ends_with("</VTKFile>"));

        let bad = vec![(f64::INFINITY, "x.vtu".to_string())];
        let err = write_pvd(&dir.join("bad.pvd"), &bad).unwrap_err();
        assert_eq!(err.kind(), io::ErrorKind::InvalidData);
        assert!(!dir.join("bad.pvd").exists());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
