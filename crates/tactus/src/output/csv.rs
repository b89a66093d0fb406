//! A tiny CSV writer for time series and benchmark tables.
//!
//! Numbers are written in Rust's shortest round-trip form, so parsing a cell
//! back with `str::parse::<f64>` gives exactly the value that was written.
//! Non-finite values are refused: NaN never reaches an output file.

use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::Path;

/// CSV file with a fixed header; every row must have one value per column.
pub struct CsvWriter {
    out: BufWriter<File>,
    header: Vec<String>,
}

impl CsvWriter {
    /// Create (truncate) `path` and write the header line.
    pub fn create(path: impl AsRef<Path>, header: &[&str]) -> io::Result<Self> {
        if header.is_empty() {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                "csv header needs at least one column",
            ));
        }
        let mut out = BufWriter::new(File::create(path)?);
        let line: Vec<String> = header.iter().map(|h| quote(h)).collect();
        writeln!(out, "{}", line.join(","))?;
        Ok(Self {
            out,
            header: header.iter().map(|h| h.to_string()).collect(),
        })
    }

    /// The column names given to [`CsvWriter::create`].
    pub fn header(&self) -> &[String] {
        &self.header
    }

    /// Write one row of numbers (one per header column).
    ///
    /// Errors (`InvalidInput`) on a wrong column count, and (`InvalidData`,
    /// naming the column) on a NaN or infinite value; nothing is written then.
    pub fn row(&mut self, values: &[f64]) -> io::Result<()> {
        self.check(0, values)?;
        let mut line = String::with_capacity(values.len() * 12);
        for (i, v) in values.iter().enumerate() {
            if i > 0 {
                line.push(',');
            }
            push_number(&mut line, *v);
        }
        line.push('\n');
        self.out.write_all(line.as_bytes())
    }

    /// Write one row whose first column is the text `label` (quoted if it
    /// contains a comma, quote or line break) followed by numbers; the header
    /// counts the label column.
    pub fn row_with_label(&mut self, label: &str, values: &[f64]) -> io::Result<()> {
        self.check(1, values)?;
        let mut line = quote(label);
        for v in values {
            line.push(',');
            push_number(&mut line, *v);
        }
        line.push('\n');
        self.out.write_all(line.as_bytes())
    }

    /// Flush buffered rows to the file.
    pub fn flush(&mut self) -> io::Result<()> {
        self.out.flush()
    }

    fn check(&self, first: usize, values: &[f64]) -> io::Result<()> {
        if first + values.len() != self.header.len() {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                format!(
                    "csv row has {} columns but the header has {}",
                    first + values.len(),
                    self.header.len()
                ),
            ));
        }
        if let Some(i) = values.iter().position(|v| !v.is_finite()) {
            return Err(io::Error::new(
                io::ErrorKind::InvalidData,
                format!(
                    "csv column '{}' has non-finite value {}",
                    self.header[first + i],
                    values[i]
                ),
            ));
        }
        Ok(())
    }
}

/// Shortest round-trip representation. Plain `{}` is used for ordinary
/// magnitudes; very large or small ones use `{:e}` (also shortest round-trip)
/// so that e.g. 1e-300 does not become 300 zeros.
fn push_number(line: &mut String, v: f64) {
    use std::fmt::Write as _;
    let a = v.abs();
    if a != 0.0 && !(1e-5..1e16).contains(&a) {
        let _ = write!(line, "{v:e}");
    } else {
        let _ = write!(line, "{v}");
    }
}

fn quote(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(name: &str) -> std::path::PathBuf {
        std::env::temp_dir().join(format!("tactus-csv-test-{}-{name}.csv", std::process::id()))
    }

    #[test]
    fn numbers_round_trip() {
        let path = tmp("roundtrip");
        let values = [
            0.0,
            -0.0,
            0.1 + 0.2,
            1.0 / 3.0,
            -2.5e-7,
            1.0e-300,
            f64::MIN_POSITIVE,
            5e-324,
            123456789.0,
            1.0e16,
            f64::MAX,
            -1.0,
            std::f64::consts::PI,
        ];
        let names: Vec<String> = (0..values.len()).map(|i| format!("c{i}")).collect();
        let header: Vec<&str> = names.iter().map(|s| s.as_str()).collect();
        let mut w = CsvWriter::create(&path, &header).unwrap();
        w.row(&values).unwrap();
        w.row(&values.map(|v| -v)).unwrap();
        w.flush().unwrap();
        drop(w);

        let text = std::fs::read_to_string(&path).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 3);
        assert_eq!(lines[0], header.join(","));
        for (line, scale) in lines[1..].iter().zip([1.0, -1.0]) {
            let got: Vec<f64> = line.split(',').map(|c| c.parse().unwrap()).collect();
            assert_eq!(got.len(), values.len());
            for (g, v) in got.iter().zip(values) {
                assert_eq!(g.to_bits(), (v * scale).to_bits(), "{line}");
            }
        }
        // Ordinary magnitudes stay in plain notation.
        assert!(lines[1].contains(",0.30000000000000004,"));
        assert!(lines[1].contains(",123456789,"));
        assert!(lines[1].contains(",1e-300,"));
        let _ = std::fs::remove_file(&path);
    }

    #[test]
    fn labels_and_quoting() {
        let path = tmp("labels");
        let mut w = CsvWriter::create(&path, &["case", "n", "time, s"]).unwrap();
        assert_eq!(w.header().len(), 3);
        w.row_with_label("dam break", &[1000.0, 0.5]).unwrap();
        w.row_with_label("say \"hi\", twice", &[2.0, 0.25]).unwrap();
        w.flush().unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(
            text,
            "case,n,\"time, s\"\ndam break,1000,0.5\n\"say \"\"hi\"\", twice\",2,0.25\n"
        );
        let _ = std::fs::remove_file(&path);
    }

    #[test]
    fn rejects_bad_rows_without_writing() {
        let path = tmp("bad");
        let mut w = CsvWriter::create(&path, &["t", "energy", "mass"]).unwrap();
        let e = w.row(&[1.0, 2.0]).unwrap_err();
        assert_eq!(e.kind(), io::ErrorKind::InvalidInput);
        let e = w.row_with_label("x", &[1.0, 2.0, 3.0]).unwrap_err();
        assert_eq!(e.kind(), io::ErrorKind::InvalidInput);
        let e = w.row(&[0.0, f64::NAN, 1.0]).unwrap_err();
        assert_eq!(e.kind(), io::ErrorKind::InvalidData);
        assert!(e.to_string().contains("'energy'"), "{e}");
        let e = w
            .row_with_label("x", &[f64::NEG_INFINITY, 1.0])
            .unwrap_err();
        assert!(e.to_string().contains("'energy'"), "{e}");
        let e = w.row(&[0.0, 1.0, f64::INFINITY]).unwrap_err();
        assert!(e.to_string().contains("'mass'"), "{e}");
        w.row(&[0.5, 1.5, 2.5]).unwrap();
        w.flush().unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(text, "t,energy,mass\n0.5,1.5,2.5\n");
        assert!(CsvWriter::create(&path, &[]).is_err());
        let _ = std::fs::remove_file(&path);
    }
}
