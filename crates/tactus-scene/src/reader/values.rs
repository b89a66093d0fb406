//! Typed value getters: a finite number, a real that fits an f32 (or an f64), a vector of three, a
//! string, a boolean, each with an error naming the field and what is allowed.

use glam::{DVec3, Vec3};
use toml::de::DeValue;

use super::{Cx, Val, VALUE};

impl Cx<'_> {
    /// Any finite number (integers accepted); `want` says what is allowed, e.g. "a positive number (m)".
    pub(super) fn number(&mut self, v: &Val<'_>, field: &str, want: &str) -> Option<f64> {
        let x = match v.get_ref() {
            DeValue::Integer(i) => match i64::from_str_radix(i.as_str(), i.radix()) {
                Ok(n) => Some(n as f64),
                Err(_) if i.radix() == 10 => i.as_str().parse::<f64>().ok(),
                Err(_) => None,
            },
            DeValue::Float(x) => x.as_str().parse::<f64>().ok(),
            _ => {
                let got = self.describe(v);
                self.err(VALUE, v.span(), field, format!("expected {want}, got {got}"));
                return None;
            }
        };
        match x {
            Some(x) if x.is_finite() => Some(x),
            _ => {
                let got = self.snippet(&v.span());
                self.err(VALUE, v.span(), field, format!("must be {want} (finite), got {got}"));
                None
            }
        }
    }

    /// A number that fits an f32 and passes `ok` both before and after rounding to f32.
    pub(super) fn real(&mut self, v: &Val<'_>, field: &str, want: &str, ok: impl Fn(f64) -> bool) -> Option<f32> {
        let x = self.number(v, field, want)?;
        let y = x as f32;
        let got = self.snippet(&v.span());
        if !y.is_finite() {
            self.err(VALUE, v.span(), field, format!("must be {want}, got {got}, which is too large (at most 3.4e38)"));
            return None;
        }
        if !ok(x) {
            self.err(VALUE, v.span(), field, format!("must be {want}, got {got}"));
            return None;
        }
        if !ok(y as f64) {
            self.err(VALUE, v.span(), field, format!("must be {want}, got {got}, which rounds to {y} in single precision"));
            return None;
        }
        Some(y)
    }

    pub(super) fn positive(&mut self, v: &Val<'_>, field: &str, unit: &str) -> Option<f32> {
        self.real(v, field, &format!("a positive number ({unit})"), |x| x > 0.0)
    }

    pub(super) fn non_negative(&mut self, v: &Val<'_>, field: &str, unit: &str) -> Option<f32> {
        self.real(v, field, &format!("a number ≥ 0 ({unit})"), |x| x >= 0.0)
    }

    /// Exactly three numbers, each passing `ok`; `want` describes one element.
    pub(super) fn vec3(&mut self, v: &Val<'_>, field: &str, want: &str, ok: impl Fn(f64) -> bool) -> Option<Vec3> {
        let DeValue::Array(items) = v.get_ref() else {
            let got = self.describe(v);
            self.err(VALUE, v.span(), field, format!("expected an array of 3 numbers [x, y, z], each {want}, got {got}"));
            return None;
        };
        if items.len() != 3 {
            let got = self.snippet(&v.span());
            self.err(
                VALUE,
                v.span(),
                field,
                format!("expected exactly 3 numbers [x, y, z], each {want}, got {} ({got})", items.len()),
            );
            return None;
        }
        let mut out = [0.0f32; 3];
        let mut good = true;
        for (i, item) in items.iter().enumerate() {
            match self.real(item, &format!("{field}[{i}]"), want, &ok) {
                Some(x) => out[i] = x,
                None => good = false,
            }
        }
        good.then(|| Vec3::from_array(out))
    }

    pub(super) fn string<'a>(&mut self, v: &'a Val<'_>, field: &str, want: &str) -> Option<&'a str> {
        match v.get_ref() {
            DeValue::String(s) => Some(s.as_ref()),
            _ => {
                let got = self.describe(v);
                self.err(VALUE, v.span(), field, format!("expected {want}, got {got}"));
                None
            }
        }
    }

    pub(super) fn boolean(&mut self, v: &Val<'_>, field: &str) -> Option<bool> {
        match v.get_ref() {
            DeValue::Boolean(b) => Some(*b),
            _ => {
                let got = self.describe(v);
                self.err(VALUE, v.span(), field, format!("expected true or false, got {got}"));
                None
            }
        }
    }

    /// A finite f64 passing `ok`.
    pub(super) fn real64(&mut self, v: &Val<'_>, field: &str, want: &str, ok: impl Fn(f64) -> bool) -> Option<f64> {
        let x = self.number(v, field, want)?;
        if !ok(x) {
            let got = self.snippet(&v.span());
            self.err(VALUE, v.span(), field, format!("must be {want}, got {got}"));
            return None;
        }
        Some(x)
    }

    pub(super) fn vec3_64(&mut self, v: &Val<'_>, field: &str, want: &str) -> Option<DVec3> {
        self.vec3(v, field, want, |_| true).map(|_| ())?;
        // Re-read in double precision (vec3 checked shape, types and finiteness).
        let DeValue::Array(items) = v.get_ref() else { return None };
        let mut out = [0.0; 3];
        for (i, item) in items.iter().enumerate() {
            out[i] = self.number(item, &format!("{field}[{i}]"), want)?;
        }
        Some(DVec3::from_array(out))
    }
}
