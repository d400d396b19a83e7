//! Snapshots as VTK XML UnstructuredGrid (`.vtu`) files for ParaView.
//!
//! Each particle is a point with one `VTK_VERTEX` cell (without cells
//! ParaView shows nothing until a filter is applied). Point data: the
//! velocity as a 3-vector and id, mass, h, rho, u, p as scalars (the
//! optional ones where present); the time goes into the `TimeValue` field
//! that ParaView reads as the time of the file. Positions and velocities
//! of 1D/2D runs are padded with zeros to three components, as VTK
//! requires.
//!
//! The base64 encoding stores the f64 bits exactly and is compact; ASCII
//! is for reading by eye (it uses the same shortest round-trip numbers,
//! but some readers reject subnormals and NaN in text).

use std::fmt;
use std::io::{self, Write};
use std::path::{Path, PathBuf};

use crate::atomic;
use crate::snapshot::{push_f64, Field, Snapshot, SnapshotError};

/// How the arrays are stored inside the XML.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum VtkEncoding {
    /// Human-readable numbers.
    Ascii,
    /// Inline base64 of little-endian binary (`format="binary"`).
    #[default]
    Base64,
}

#[derive(Debug)]
pub struct VtkError {
    pub path: PathBuf,
    pub kind: VtkErrorKind,
}

#[derive(Debug)]
pub enum VtkErrorKind {
    Io(io::Error),
    /// The snapshot's arrays do not fit together.
    Invalid(SnapshotError),
}

impl fmt::Display for VtkError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let p = self.path.display();
        match &self.kind {
            VtkErrorKind::Io(e) => write!(f, "{p}: {e}"),
            VtkErrorKind::Invalid(e) => write!(f, "{p}: cannot write snapshot: {e}"),
        }
    }
}

impl std::error::Error for VtkError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match &self.kind {
            VtkErrorKind::Io(e) => Some(e),
            VtkErrorKind::Invalid(e) => Some(e),
        }
    }
}

/// Standard base64 (RFC 4648) with padding, as VTK reads it.
pub(crate) fn base64_encode(bytes: &[u8], out: &mut String) {
    const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    for chunk in bytes.chunks(3) {
        let b = [
            chunk[0],
            chunk.get(1).copied().unwrap_or(0),
            chunk.get(2).copied().unwrap_or(0),
        ];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        for (i, shift) in [18, 12, 6, 0].into_iter().enumerate() {
            if i <= chunk.len() {
                out.push(ALPHABET[((n >> shift) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
}

/// The values of one DataArray, in the element type VTK is told.
enum Values<'a> {
    F64(Box<dyn Fn(usize) -> f64 + 'a>),
    U64(Box<dyn Fn(usize) -> u64 + 'a>),
    I64(Box<dyn Fn(usize) -> i64 + 'a>),
    U8(u8),
}

impl Values<'_> {
    fn type_name(&self) -> &'static str {
        match self {
            Values::F64(_) => "Float64",
            Values::U64(_) => "UInt64",
            Values::I64(_) => "Int64",
            Values::U8(_) => "UInt8",
        }
    }
}

fn write_array(
    w: &mut impl Write,
    name: Option<&str>,
    components: usize,
    count: usize,
    values: Values<'_>,
    encoding: VtkEncoding,
) -> io::Result<()> {
    let name = name.map(|n| format!(" Name=\"{n}\"")).unwrap_or_default();
    let format = match encoding {
        VtkEncoding::Ascii => "ascii",
        VtkEncoding::Base64 => "binary",
    };
    writeln!(
        w,
        "        <DataArray type=\"{}\"{name} NumberOfComponents=\"{components}\" \
         format=\"{format}\">",
        values.type_name()
    )?;
    let total = count * components;
    let mut text = String::new();
    match encoding {
        VtkEncoding::Ascii => {
            // Line breaks keep lines short for editors and diff tools.
            for i in 0..total {
                text.push(if i % 6 == 0 { '\n' } else { ' ' });
                match &values {
                    Values::F64(f) => push_f64(&mut text, f(i)),
                    Values::U64(f) => text.push_str(&f(i).to_string()),
                    Values::I64(f) => text.push_str(&f(i).to_string()),
                    Values::U8(v) => text.push_str(&v.to_string()),
                }
            }
        }
        VtkEncoding::Base64 => {
            let size = match &values {
                Values::U8(_) => 1,
                _ => 8,
            };
            // header_type="UInt64": byte count, then the data, encoded as
            // one base64 stream.
            let mut raw = Vec::with_capacity(8 + total * size);
            raw.extend_from_slice(&((total * size) as u64).to_le_bytes());
            for i in 0..total {
                match &values {
                    Values::F64(f) => raw.extend_from_slice(&f(i).to_le_bytes()),
                    Values::U64(f) => raw.extend_from_slice(&f(i).to_le_bytes()),
                    Values::I64(f) => raw.extend_from_slice(&f(i).to_le_bytes()),
                    Values::U8(v) => raw.push(*v),
                }
            }
            text.push('\n');
            base64_encode(&raw, &mut text);
        }
    }
    w.write_all(text.as_bytes())?;
    writeln!(w, "\n        </DataArray>")
}

/// Writes `snap` as a `.vtu` file. Only the shape is checked (a NaN state
/// can still be looked at); an existing file is replaced only once the
/// new one is complete.
pub fn write_vtu(path: &Path, snap: &Snapshot, encoding: VtkEncoding) -> Result<(), VtkError> {
    let err = |kind| VtkError {
        path: path.to_path_buf(),
        kind,
    };
    snap.check_shape()
        .map_err(|e| err(VtkErrorKind::Invalid(e)))?;
    let io_err = |e| err(VtkErrorKind::Io(e));
    let n = snap.len();
    let dim = snap.dim;
    atomic::replace_streaming(path, io_err, |w| {
        write_document(w, snap, n, dim, encoding).map_err(io_err)
    })
}

/// Component-interleaved xyz with zeros beyond `dim`.
fn padded(v: &[Vec<f64>; 3], dim: usize) -> impl Fn(usize) -> f64 + '_ {
    move |i| {
        let k = i % 3;
        if k < dim {
            v[k][i / 3]
        } else {
            0.0
        }
    }
}

fn write_document(
    w: &mut impl Write,
    snap: &Snapshot,
    n: usize,
    dim: usize,
    encoding: VtkEncoding,
) -> io::Result<()> {
    let mut time = String::new();
    push_f64(&mut time, snap.time);
    writeln!(w, "<?xml version=\"1.0\"?>")?;
    writeln!(
        w,
        "<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" \
         byte_order=\"LittleEndian\" header_type=\"UInt64\">"
    )?;
    writeln!(w, "  <UnstructuredGrid>")?;
    writeln!(w, "    <FieldData>")?;
    writeln!(
        w,
        "      <DataArray type=\"Float64\" Name=\"TimeValue\" NumberOfTuples=\"1\" \
         format=\"ascii\">{time}</DataArray>"
    )?;
    writeln!(
        w,
        "      <DataArray type=\"UInt64\" Name=\"Step\" NumberOfTuples=\"1\" \
         format=\"ascii\">{}</DataArray>",
        snap.step
    )?;
    writeln!(w, "    </FieldData>")?;
    writeln!(
        w,
        "    <Piece NumberOfPoints=\"{n}\" NumberOfCells=\"{n}\">"
    )?;
    let scalars = if snap.rho.is_some() { "rho" } else { "mass" };
    writeln!(
        w,
        "      <PointData Scalars=\"{scalars}\" Vectors=\"velocity\">"
    )?;
    write_array(
        w,
        Some("velocity"),
        3,
        n,
        Values::F64(Box::new(padded(&snap.vel, dim))),
        encoding,
    )?;
    write_array(
        w,
        Some("id"),
        1,
        n,
        Values::U64(Box::new(|i| snap.id[i])),
        encoding,
    )?;
    for (field, values) in snap.float_fields() {
        let name = match field {
            Field::Pos(_) | Field::Vel(_) | Field::Id => continue,
            Field::Mass => "mass",
            other => other.csv_name(),
        };
        write_array(
            w,
            Some(name),
            1,
            n,
            Values::F64(Box::new(move |i| values[i])),
            encoding,
        )?;
    }
    writeln!(w, "      </PointData>")?;
    writeln!(w, "      <Points>")?;
    write_array(
        w,
        None,
        3,
        n,
        Values::F64(Box::new(padded(&snap.pos, dim))),
        encoding,
    )?;
    writeln!(w, "      </Points>")?;
    writeln!(w, "      <Cells>")?;
    write_array(
        w,
        Some("connectivity"),
        1,
        n,
        Values::I64(Box::new(|i| i as i64)),
        encoding,
    )?;
    write_array(
        w,
        Some("offsets"),
        1,
        n,
        Values::I64(Box::new(|i| i as i64 + 1)),
        encoding,
    )?;
    // 1 = VTK_VERTEX.
    write_array(w, Some("types"), 1, n, Values::U8(1), encoding)?;
    writeln!(w, "      </Cells>")?;
    writeln!(w, "    </Piece>")?;
    writeln!(w, "  </UnstructuredGrid>")?;
    writeln!(w, "</VTKFile>")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::snapshot::tests::sample;
    use std::collections::HashMap;
    use std::fs;

    fn base64_decode(text: &str) -> Vec<u8> {
        let val = |c: u8| match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' => 62,
            b'/' => 63,
            _ => panic!("bad base64 {c}"),
        };
        let clean: Vec<u8> = text.bytes().filter(|c| !c.is_ascii_whitespace()).collect();
        let mut out = Vec::new();
        for quad in clean.chunks(4) {
            let pad = quad.iter().filter(|&&c| c == b'=').count();
            let mut n = 0u32;
            for &c in quad {
                n = (n << 6) | if c == b'=' { 0 } else { u32::from(val(c)) };
            }
            let bytes = [(n >> 16) as u8, (n >> 8) as u8, n as u8];
            out.extend_from_slice(&bytes[..3 - pad]);
        }
        out
    }

    /// One parsed DataArray: its attributes and its values as raw bits
    /// (f64 bits, or the integer itself).
    struct Array {
        attrs: HashMap<String, String>,
        bits: Vec<u64>,
    }

    /// Just enough XML to read back what `write_vtu` writes.
    fn parse(text: &str) -> (HashMap<String, String>, Vec<Array>) {
        let attrs_of = |tag: &str| -> HashMap<String, String> {
            let mut m = HashMap::new();
            let mut rest = tag;
            while let Some(eq) = rest.find("=\"") {
                let key = rest[..eq].rsplit([' ', '\n']).next().unwrap().to_string();
                let after = &rest[eq + 2..];
                let end = after.find('"').unwrap();
                m.insert(key, after[..end].to_string());
                rest = &after[end + 1..];
            }
            m
        };
        let piece_at = text.find("<Piece ").unwrap();
        let piece_end = piece_at + text[piece_at..].find('>').unwrap();
        let piece = attrs_of(&text[piece_at..piece_end]);
        let mut arrays = Vec::new();
        let mut rest = text;
        while let Some(start) = rest.find("<DataArray ") {
            let open_end = start + rest[start..].find('>').unwrap();
            let attrs = attrs_of(&rest[start..open_end]);
            let close = open_end + rest[open_end..].find("</DataArray>").unwrap();
            let body = &rest[open_end + 1..close];
            let ty = attrs["type"].as_str();
            let bits: Vec<u64> = if attrs["format"] == "ascii" {
                body.split_whitespace()
                    .map(|t| match ty {
                        "Float64" => t.parse::<f64>().unwrap().to_bits(),
                        "Int64" => t.parse::<i64>().unwrap() as u64,
                        _ => t.parse::<u64>().unwrap(),
                    })
                    .collect()
            } else {
                let raw = base64_decode(body);
                let size = if ty == "UInt8" { 1 } else { 8 };
                let len = u64::from_le_bytes(raw[..8].try_into().unwrap()) as usize;
                assert_eq!(len, raw.len() - 8, "header byte count");
                raw[8..]
                    .chunks(size)
                    .map(|c| {
                        let mut b = [0u8; 8];
                        b[..size].copy_from_slice(c);
                        u64::from_le_bytes(b)
                    })
                    .collect()
            };
            arrays.push(Array { attrs, bits });
            rest = &rest[close..];
        }
        (piece, arrays)
    }

    fn check(snap: &Snapshot, encoding: VtkEncoding) {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("s.vtu");
        write_vtu(&p, snap, encoding).unwrap();
        let text = fs::read_to_string(&p).unwrap();
        assert!(text.starts_with("<?xml"));
        let (piece, arrays) = parse(&text);
        let n = snap.len();
        assert_eq!(piece["NumberOfPoints"], n.to_string());
        assert_eq!(piece["NumberOfCells"], n.to_string());
        let by_name = |name: &str| {
            arrays
                .iter()
                .find(|a| a.attrs.get("Name").map(String::as_str) == Some(name))
                .unwrap_or_else(|| panic!("no array {name}"))
        };
        let f64s = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        let padded = |v: &[Vec<f64>; 3]| {
            (0..3 * n)
                .map(|i| {
                    if i % 3 < snap.dim {
                        v[i % 3][i / 3].to_bits()
                    } else {
                        0.0f64.to_bits()
                    }
                })
                .collect::<Vec<_>>()
        };
        let points = arrays
            .iter()
            .find(|a| !a.attrs.contains_key("Name"))
            .unwrap();
        assert_eq!(points.attrs["NumberOfComponents"], "3");
        assert_eq!(points.bits, padded(&snap.pos));
        let vel = by_name("velocity");
        assert_eq!(vel.attrs["NumberOfComponents"], "3");
        assert_eq!(vel.bits, padded(&snap.vel));
        assert_eq!(by_name("id").bits, snap.id);
        assert_eq!(by_name("mass").bits, f64s(&snap.mass));
        assert_eq!(by_name("u").bits, f64s(&snap.u));
        for (name, v) in [("h", &snap.h), ("rho", &snap.rho), ("p", &snap.p)] {
            match v {
                Some(v) => assert_eq!(by_name(name).bits, f64s(v)),
                None => assert!(!text.contains(&format!("Name=\"{name}\""))),
            }
        }
        assert_eq!(by_name("TimeValue").bits, vec![snap.time.to_bits()]);
        assert_eq!(
            by_name("connectivity").bits,
            (0..n as u64).collect::<Vec<_>>()
        );
        assert_eq!(by_name("offsets").bits, (1..=n as u64).collect::<Vec<_>>());
        assert_eq!(by_name("types").bits, vec![1; n]);
    }

    #[test]
    fn base64_matches_rfc4648_vectors() {
        for (input, expected) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            let mut s = String::new();
            base64_encode(input.as_bytes(), &mut s);
            assert_eq!(s, expected);
            assert_eq!(base64_decode(&s), input.as_bytes());
        }
    }

    #[test]
    fn binary_and_ascii_read_back_exactly() {
        for dim in 1..=3 {
            for n in [0, 1, 2, 3, 17] {
                let mut s = sample(dim, n);
                check(&s, VtkEncoding::Base64);
                check(&s, VtkEncoding::Ascii);
                s.rho = None;
                s.p = None;
                check(&s, VtkEncoding::Base64);
            }
        }
    }

    #[test]
    fn bad_shape_is_an_error_and_keeps_old_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("s.vtu");
        fs::write(&p, "old").unwrap();
        let mut s = sample(2, 4);
        s.id.push(99);
        let e = write_vtu(&p, &s, VtkEncoding::Base64).unwrap_err();
        assert!(matches!(e.kind, VtkErrorKind::Invalid(_)));
        assert!(e.to_string().contains("s.vtu"));
        assert_eq!(fs::read_to_string(&p).unwrap(), "old");
    }
}
