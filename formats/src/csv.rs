//! The project's CSV files: particle snapshots and per-step diagnostics.
//!
//! Snapshot columns are `id, x[, y[, z]], vx[, vy[, vz]], m, h, rho, u, p`
//! (by dimension; h, rho and p only where present). Floats are written in
//! shortest round-trip form, so reading a file back gives the same bits.
//!
//! Time, step, gamma and the box are not columns. They can go into an
//! optional first line `# simd-sph dim=2 time=.. step=.. gamma=.. box=a,b,c
//! periodic=1,0,0`, which the reader understands; without it the reader
//! uses time 0, step 0, gamma 5/3 and an open box. The comment is off by
//! default because plain CSV tools (pandas without `comment='#'`,
//! spreadsheets) would take it for the header.

use std::fmt;
use std::fs::{self, File, OpenOptions};
use std::io::{self, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use crate::atomic;
use crate::snapshot::{push_f64, Field, Snapshot, SnapshotError, DEFAULT_GAMMA};

/// What a CSV reader or writer could not do, and where.
#[derive(Debug)]
pub struct CsvError {
    pub path: PathBuf,
    pub kind: CsvErrorKind,
}

#[derive(Debug)]
pub enum CsvErrorKind {
    Io(io::Error),
    /// The file has no header row.
    NoHeader,
    /// A header name is unknown, repeated or out of place (1-based column).
    BadHeader {
        column: usize,
        name: String,
        reason: &'static str,
    },
    /// A required column is absent from the header.
    MissingColumn(&'static str),
    /// A data row has the wrong number of fields (1-based line).
    ColumnCount {
        line: usize,
        expected: usize,
        found: usize,
    },
    /// A field is not a number, not finite or not an integer id.
    BadValue {
        line: usize,
        column: String,
        text: String,
        reason: &'static str,
    },
    /// The `# simd-sph` comment line is malformed.
    BadMeta {
        line: usize,
        text: String,
    },
    /// The values parse but break a snapshot rule; `line` is the
    /// particle's line where the rule is about one particle.
    Invalid {
        line: Option<usize>,
        error: SnapshotError,
    },
}

impl CsvError {
    fn new(path: &Path, kind: CsvErrorKind) -> CsvError {
        CsvError {
            path: path.to_path_buf(),
            kind,
        }
    }
}

impl fmt::Display for CsvError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let p = self.path.display();
        match &self.kind {
            CsvErrorKind::Io(e) => write!(f, "{p}: {e}"),
            CsvErrorKind::NoHeader => write!(f, "{p}: no header row"),
            CsvErrorKind::BadHeader {
                column,
                name,
                reason,
            } => write!(f, "{p}: header column {column} '{name}': {reason}"),
            CsvErrorKind::MissingColumn(name) => write!(f, "{p}: header lacks column '{name}'"),
            CsvErrorKind::ColumnCount {
                line,
                expected,
                found,
            } => write!(f, "{p}:{line}: {found} fields, header has {expected}"),
            CsvErrorKind::BadValue {
                line,
                column,
                text,
                reason,
            } => write!(f, "{p}:{line}: column '{column}': '{text}' {reason}"),
            CsvErrorKind::BadMeta { line, text } => {
                write!(f, "{p}:{line}: malformed simd-sph comment: {text}")
            }
            CsvErrorKind::Invalid {
                line: Some(line),
                error,
            } => write!(f, "{p}:{line}: {error}"),
            CsvErrorKind::Invalid { line: None, error } => write!(f, "{p}: {error}"),
        }
    }
}

impl std::error::Error for CsvError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match &self.kind {
            CsvErrorKind::Io(e) => Some(e),
            CsvErrorKind::Invalid { error, .. } => Some(error),
            _ => None,
        }
    }
}

/// Whether [`write_snapshot`] writes the `# simd-sph ...` metadata line.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum MetaLine {
    /// Plain CSV: the header row is the first line.
    #[default]
    Omit,
    /// Keep time, step, gamma and box in a leading comment line.
    Write,
}

const META_TAG: &str = "# simd-sph";

/// The header row for a snapshot's columns.
pub fn snapshot_header(snap: &Snapshot) -> String {
    let mut names = vec![Field::Id.csv_name()];
    names.extend(snap.float_fields().iter().map(|(f, _)| f.csv_name()));
    names.join(",")
}

/// Writes `snap` as CSV. Only the shape is checked, so a NaN state can be
/// dumped for a post-mortem (the reader will reject it, naming the value).
/// An existing file is replaced only once the new one is complete.
pub fn write_snapshot(path: &Path, snap: &Snapshot, meta: MetaLine) -> Result<(), CsvError> {
    write_snapshot_parts(path, snap, std::iter::empty(), meta)
}

/// Writes `first` and then the particles of `rest`, consecutive parts of
/// one snapshot (the same fields; `first` gives time, step, box and the
/// header), as one CSV file: a large state is written part by part
/// without a whole second copy of it in f64.
pub fn write_snapshot_parts(
    path: &Path,
    first: &Snapshot,
    rest: impl IntoIterator<Item = Snapshot>,
    meta: MetaLine,
) -> Result<(), CsvError> {
    let io_err = |e| CsvError::new(path, CsvErrorKind::Io(e));
    let invalid = |error| CsvError::new(path, CsvErrorKind::Invalid { line: None, error });
    first.check_shape().map_err(invalid)?;
    atomic::replace_streaming(path, io_err, |w| {
        let mut line = String::with_capacity(256);
        let snap = first;
        if meta == MetaLine::Write {
            line.push_str(META_TAG);
            line.push_str(&format!(" dim={} time=", snap.dim));
            push_f64(&mut line, snap.time);
            line.push_str(&format!(" step={} gamma=", snap.step));
            push_f64(&mut line, snap.gamma);
            line.push_str(" box=");
            for (k, &b) in snap.box_size.iter().enumerate() {
                if k > 0 {
                    line.push(',');
                }
                push_f64(&mut line, b);
            }
            let p = snap.periodic.map(|b| if b { "1" } else { "0" });
            line.push_str(&format!(" periodic={}\n", p.join(",")));
        }
        let header = snapshot_header(snap);
        line.push_str(&header);
        line.push('\n');
        w.write_all(line.as_bytes()).map_err(io_err)?;
        let mut write_rows = |snap: &Snapshot| -> Result<(), CsvError> {
            let fields = snap.float_fields();
            for i in 0..snap.len() {
                line.clear();
                line.push_str(&snap.id[i].to_string());
                for (_, v) in &fields {
                    line.push(',');
                    push_f64(&mut line, v[i]);
                }
                line.push('\n');
                w.write_all(line.as_bytes()).map_err(io_err)?;
            }
            Ok(())
        };
        write_rows(first)?;
        for part in rest {
            part.check_shape().map_err(invalid)?;
            if snapshot_header(&part) != header {
                return Err(invalid(crate::snapshot::SnapshotError::Header {
                    name: "snapshot part",
                    value: part.len() as f64,
                    rule: "every part must have the fields of the first",
                }));
            }
            write_rows(&part)?;
        }
        Ok(())
    })
}

/// Which snapshot field each column of a file holds.
fn parse_header(path: &Path, header: &str) -> Result<(usize, Vec<Field>), CsvError> {
    let mut cols = Vec::new();
    for (c, raw) in header.split(',').enumerate() {
        let name = raw.trim();
        let field = match name {
            "id" => Field::Id,
            "x" => Field::Pos(0),
            "y" => Field::Pos(1),
            "z" => Field::Pos(2),
            "vx" => Field::Vel(0),
            "vy" => Field::Vel(1),
            "vz" => Field::Vel(2),
            "m" => Field::Mass,
            "h" => Field::H,
            "rho" => Field::Rho,
            "u" => Field::U,
            "p" => Field::P,
            _ => {
                return Err(CsvError::new(
                    path,
                    CsvErrorKind::BadHeader {
                        column: c + 1,
                        name: name.to_string(),
                        reason: "unknown column",
                    },
                ))
            }
        };
        if cols.contains(&field) {
            return Err(CsvError::new(
                path,
                CsvErrorKind::BadHeader {
                    column: c + 1,
                    name: name.to_string(),
                    reason: "repeated column",
                },
            ));
        }
        cols.push(field);
    }
    let has = |f: Field| cols.contains(&f);
    let dim = (0..3).take_while(|&k| has(Field::Pos(k))).count();
    let column_of = |f: Field| cols.iter().position(|&g| g == f).unwrap_or(0) + 1;
    for k in 0..3 {
        for f in [Field::Pos(k), Field::Vel(k)] {
            if k < dim.max(1) && !has(f) {
                return Err(CsvError::new(
                    path,
                    CsvErrorKind::MissingColumn(f.csv_name()),
                ));
            }
            if k >= dim && has(f) {
                let why = if matches!(f, Field::Pos(_)) {
                    "position column without the ones before it"
                } else {
                    "velocity component beyond the dimension of the positions"
                };
                return Err(CsvError::new(
                    path,
                    CsvErrorKind::BadHeader {
                        column: column_of(f),
                        name: f.csv_name().to_string(),
                        reason: why,
                    },
                ));
            }
        }
    }
    for f in [Field::Id, Field::Mass, Field::U] {
        if !has(f) {
            return Err(CsvError::new(
                path,
                CsvErrorKind::MissingColumn(f.csv_name()),
            ));
        }
    }
    Ok((dim, cols))
}

fn triple(v: &str) -> Option<Vec<&str>> {
    let parts: Vec<&str> = v.split(',').collect();
    (parts.len() == 3).then_some(parts)
}

/// Applies a `# simd-sph key=value ...` line to `snap`; returns its `dim`.
fn parse_meta(snap: &mut Snapshot, text: &str) -> Option<usize> {
    let mut dim = None;
    for token in text.strip_prefix(META_TAG)?.split_whitespace() {
        let (key, value) = token.split_once('=')?;
        match key {
            "dim" => dim = Some(value.parse().ok()?),
            "time" => snap.time = value.parse().ok()?,
            "step" => snap.step = value.parse().ok()?,
            "gamma" => snap.gamma = value.parse().ok()?,
            "box" => {
                for (k, t) in triple(value)?.into_iter().enumerate() {
                    snap.box_size[k] = t.parse().ok()?;
                }
            }
            "periodic" => {
                for (k, t) in triple(value)?.into_iter().enumerate() {
                    snap.periodic[k] = match t {
                        "0" => false,
                        "1" => true,
                        _ => return None,
                    };
                }
            }
            // Unknown keys come from newer writers; they do not change
            // the meaning of the columns.
            _ => {}
        }
    }
    dim
}

/// Reads a snapshot CSV. The dimension comes from the header (x; x,y;
/// x,y,z); columns may come in any order; h, rho and p may be missing
/// (then `None`). Blank lines are skipped, `#` lines before the header are
/// comments. The result is validated; every error names the line and
/// column (or particle) and the offending text.
pub fn read_snapshot(path: &Path) -> Result<Snapshot, CsvError> {
    let text = fs::read_to_string(path).map_err(|e| CsvError::new(path, CsvErrorKind::Io(e)))?;
    let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l));

    let mut snap = Snapshot::zeroed(1, 0);
    snap.gamma = DEFAULT_GAMMA;
    let mut meta_dim = None;
    let mut meta_line = None;
    let mut header = None;
    for (no, line) in lines.by_ref() {
        let t = line.trim();
        if t.is_empty() {
            continue;
        }
        if t.starts_with('#') {
            if t.starts_with(META_TAG) {
                meta_dim = Some(parse_meta(&mut snap, t).ok_or_else(|| {
                    CsvError::new(
                        path,
                        CsvErrorKind::BadMeta {
                            line: no,
                            text: t.to_string(),
                        },
                    )
                })?);
                meta_line = Some(no);
            }
            continue;
        }
        header = Some((no, t));
        break;
    }
    let (header_line, header) =
        header.ok_or_else(|| CsvError::new(path, CsvErrorKind::NoHeader))?;
    let (dim, cols) = parse_header(path, header)?;
    if let Some(d) = meta_dim.filter(|&d| d != dim) {
        return Err(CsvError::new(
            path,
            CsvErrorKind::BadMeta {
                line: header_line,
                text: format!("comment says dim={d}, header has {dim} position columns"),
            },
        ));
    }

    let mut ids = Vec::new();
    let mut values: Vec<Vec<f64>> = vec![Vec::new(); cols.len()];
    let mut line_of = Vec::new();
    for (no, line) in lines {
        if line.trim().is_empty() {
            continue;
        }
        let found = line.split(',').count();
        if found != cols.len() {
            return Err(CsvError::new(
                path,
                CsvErrorKind::ColumnCount {
                    line: no,
                    expected: cols.len(),
                    found,
                },
            ));
        }
        for (c, raw) in line.split(',').enumerate() {
            let t = raw.trim();
            let bad = |reason| {
                CsvError::new(
                    path,
                    CsvErrorKind::BadValue {
                        line: no,
                        column: cols[c].csv_name().to_string(),
                        text: t.to_string(),
                        reason,
                    },
                )
            };
            if cols[c] == Field::Id {
                ids.push(
                    t.parse::<u64>()
                        .map_err(|_| bad("is not an unsigned integer id"))?,
                );
            } else {
                let v: f64 = t.parse().map_err(|_| bad("is not a number"))?;
                if !v.is_finite() {
                    return Err(bad("is not finite"));
                }
                values[c].push(v);
            }
        }
        line_of.push(no);
    }

    snap.dim = dim;
    snap.id = ids;
    for (c, v) in values.into_iter().enumerate() {
        match cols[c] {
            Field::Id => {}
            Field::Pos(k) => snap.pos[k] = v,
            Field::Vel(k) => snap.vel[k] = v,
            Field::Mass => snap.mass = v,
            Field::U => snap.u = v,
            Field::H => snap.h = Some(v),
            Field::Rho => snap.rho = Some(v),
            Field::P => snap.p = Some(v),
        }
    }
    snap.validate().map_err(|error| {
        let line = match &error {
            SnapshotError::Value { index, .. } => line_of.get(*index).copied(),
            SnapshotError::Header { .. } => meta_line,
            _ => None,
        };
        CsvError::new(path, CsvErrorKind::Invalid { line, error })
    })?;
    Ok(snap)
}

/// One line of the per-step diagnostics file.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DiagnosticsRow {
    pub t: f64,
    pub dt: f64,
    pub mass: f64,
    /// Total momentum; components beyond the dimension are not written.
    pub momentum: [f64; 3],
    pub ekin: f64,
    pub eth: f64,
    pub etot: f64,
    /// The work of the step (None in files from before these columns).
    pub counts: Option<StepCounts>,
}

/// The columns `active, updates, bins` of a diagnostics row.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct StepCounts {
    /// Particles updated in the step (`StepStats::active`; 0 on the row of
    /// the initial state, which no step made).
    pub active: u64,
    /// Particle-updates since the start of the run (`Simulation::updates`).
    pub updates: u64,
    /// Distinct step lengths in use after the step (`StepStats::bins`; 1
    /// with a global step, 0 on the initial row).
    pub bins: u64,
}

/// The names of the count columns, after `etot`.
const COUNT_COLUMNS: [&str; 3] = ["active", "updates", "bins"];

/// `t, dt, mass, px[, py[, pz]], ekin, eth, etot, active, updates, bins`
/// for `dim` dimensions.
pub fn diagnostics_header(dim: usize) -> String {
    diagnostics_header_of(dim, true)
}

/// The header with or without the count columns (files written before
/// them end at `etot`).
fn diagnostics_header_of(dim: usize, counts: bool) -> String {
    let p = ["px", "py", "pz"];
    let mut names = vec!["t", "dt", "mass"];
    names.extend(&p[..dim.clamp(1, 3)]);
    names.extend(["ekin", "eth", "etot"]);
    if counts {
        names.extend(COUNT_COLUMNS);
    }
    names.join(",")
}

/// Appends one diagnostics line per step, flushed each time, so that the
/// file is complete up to the last step even if the run is killed.
#[derive(Debug)]
pub struct DiagnosticsWriter {
    path: PathBuf,
    dim: usize,
    /// Whether the file has the count columns.
    counts: bool,
    file: File,
    line: String,
}

impl DiagnosticsWriter {
    fn check_dim(path: &Path, dim: usize) -> Result<(), CsvError> {
        if (1..=3).contains(&dim) {
            Ok(())
        } else {
            Err(CsvError::new(
                path,
                CsvErrorKind::Invalid {
                    line: None,
                    error: SnapshotError::Dim(dim),
                },
            ))
        }
    }

    /// Starts a new file with just the header. An existing file at `path`
    /// is replaced only once the new header is safely on disk.
    pub fn create(path: &Path, dim: usize) -> Result<DiagnosticsWriter, CsvError> {
        Self::create_layout(path, dim, true)
    }

    /// [`DiagnosticsWriter::create`] with (`counts`) or without the count
    /// columns, e.g. to continue a file written before them in its layout.
    pub fn create_layout(
        path: &Path,
        dim: usize,
        counts: bool,
    ) -> Result<DiagnosticsWriter, CsvError> {
        Self::check_dim(path, dim)?;
        let io_err = |e| CsvError::new(path, CsvErrorKind::Io(e));
        let (tmp, mut file) = atomic::create_temp(path).map_err(io_err)?;
        let done = writeln!(file, "{}", diagnostics_header_of(dim, counts))
            .and_then(|()| file.sync_all())
            .and_then(|()| fs::rename(&tmp, path));
        if let Err(e) = done {
            let _ = fs::remove_file(&tmp);
            return Err(io_err(e));
        }
        Ok(DiagnosticsWriter {
            path: path.to_path_buf(),
            dim,
            counts,
            file,
            line: String::new(),
        })
    }

    /// Continues an existing file (e.g. after a restart) in its layout,
    /// after checking that its header is one for `dim`; creates it if absent.
    pub fn append(path: &Path, dim: usize) -> Result<DiagnosticsWriter, CsvError> {
        Self::check_dim(path, dim)?;
        let io_err = |e| CsvError::new(path, CsvErrorKind::Io(e));
        let mut file = match OpenOptions::new().read(true).append(true).open(path) {
            Ok(f) => f,
            Err(e) if e.kind() == io::ErrorKind::NotFound => return Self::create(path, dim),
            Err(e) => return Err(io_err(e)),
        };
        let mut text = String::new();
        file.read_to_string(&mut text).map_err(io_err)?;
        let found = text.lines().next().unwrap_or("").trim();
        let Some(counts) = [true, false]
            .into_iter()
            .find(|&c| found == diagnostics_header_of(dim, c))
        else {
            return Err(CsvError::new(
                path,
                CsvErrorKind::BadHeader {
                    column: 1,
                    name: found.to_string(),
                    reason: "is not the diagnostics header for this dimension",
                },
            ));
        };
        // A run killed mid-line leaves no newline; start on a fresh line
        // so the new rows stay well-formed.
        if !text.ends_with('\n') {
            file.seek(SeekFrom::End(0)).map_err(io_err)?;
            file.write_all(b"\n").map_err(io_err)?;
        }
        Ok(DiagnosticsWriter {
            path: path.to_path_buf(),
            dim,
            counts,
            file,
            line: String::new(),
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Whether the file has the count columns.
    pub fn has_counts(&self) -> bool {
        self.counts
    }

    /// Writes and flushes one line. In a file with the count columns, a
    /// row without counts leaves their three cells empty; in one without,
    /// the counts are not written.
    pub fn write_row(&mut self, row: &DiagnosticsRow) -> Result<(), CsvError> {
        self.line.clear();
        let mut values = vec![row.t, row.dt, row.mass];
        values.extend(&row.momentum[..self.dim]);
        values.extend([row.ekin, row.eth, row.etot]);
        for (i, v) in values.into_iter().enumerate() {
            if i > 0 {
                self.line.push(',');
            }
            push_f64(&mut self.line, v);
        }
        if self.counts {
            match row.counts {
                Some(c) => {
                    use fmt::Write as _;
                    let _ = write!(self.line, ",{},{},{}", c.active, c.updates, c.bins);
                }
                None => self.line.push_str(",,,"),
            }
        }
        self.line.push('\n');
        self.file
            .write_all(self.line.as_bytes())
            .and_then(|()| self.file.flush())
            .map_err(|e| CsvError::new(&self.path, CsvErrorKind::Io(e)))
    }
}

/// A diagnostics file read back: its dimension, whether it has the count
/// columns, and its rows.
#[derive(Debug, Clone, PartialEq)]
pub struct Diagnostics {
    pub dim: usize,
    pub counts: bool,
    pub rows: Vec<DiagnosticsRow>,
}

/// Reads a diagnostics file back: its dimension and rows. For tests and
/// conservation checks; values must be numbers (NaN allowed, since a
/// diagnostics file is where a blow-up shows).
pub fn read_diagnostics(path: &Path) -> Result<(usize, Vec<DiagnosticsRow>), CsvError> {
    let d = read_diagnostics_file(path)?;
    Ok((d.dim, d.rows))
}

/// [`read_diagnostics`], saying also whether the file has the count
/// columns (`active, updates, bins`: whole numbers, or all three empty
/// on a row without them). Files from before those columns end at `etot`.
pub fn read_diagnostics_file(path: &Path) -> Result<Diagnostics, CsvError> {
    let text = fs::read_to_string(path).map_err(|e| CsvError::new(path, CsvErrorKind::Io(e)))?;
    let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l));
    let header = lines
        .next()
        .map(|(_, l)| l.trim())
        .ok_or_else(|| CsvError::new(path, CsvErrorKind::NoHeader))?;
    let (dim, counts) = (1..=3)
        .flat_map(|d| [(d, true), (d, false)])
        .find(|&(d, c)| diagnostics_header_of(d, c) == header)
        .ok_or_else(|| {
            CsvError::new(
                path,
                CsvErrorKind::BadHeader {
                    column: 1,
                    name: header.to_string(),
                    reason: "is not a diagnostics header",
                },
            )
        })?;
    let names: Vec<String> = header.split(',').map(str::to_string).collect();
    let reals = 6 + dim;
    let mut rows = Vec::new();
    for (no, line) in lines {
        if line.trim().is_empty() {
            continue;
        }
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        if fields.len() != names.len() {
            return Err(CsvError::new(
                path,
                CsvErrorKind::ColumnCount {
                    line: no,
                    expected: names.len(),
                    found: fields.len(),
                },
            ));
        }
        let bad = |c: usize, t: &str, reason: &'static str| {
            CsvError::new(
                path,
                CsvErrorKind::BadValue {
                    line: no,
                    column: names[c].clone(),
                    text: t.to_string(),
                    reason,
                },
            )
        };
        let mut v = Vec::with_capacity(reals);
        for (c, t) in fields[..reals].iter().enumerate() {
            v.push(t.parse::<f64>().map_err(|_| bad(c, t, "is not a number"))?);
        }
        let row_counts = if !counts || fields[reals..].iter().all(|t| t.is_empty()) {
            None
        } else {
            let mut k = [0u64; 3];
            for (j, t) in fields[reals..].iter().enumerate() {
                k[j] = t
                    .parse::<u64>()
                    .map_err(|_| bad(reals + j, t, "is not a whole number >= 0"))?;
            }
            Some(StepCounts {
                active: k[0],
                updates: k[1],
                bins: k[2],
            })
        };
        let mut momentum = [0.0; 3];
        momentum[..dim].copy_from_slice(&v[3..3 + dim]);
        rows.push(DiagnosticsRow {
            t: v[0],
            dt: v[1],
            mass: v[2],
            momentum,
            ekin: v[3 + dim],
            eth: v[4 + dim],
            etot: v[5 + dim],
            counts: row_counts,
        });
    }
    Ok(Diagnostics { dim, counts, rows })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::snapshot::tests::{assert_bitwise_eq, sample};

    fn write_text(dir: &tempfile::TempDir, text: &str) -> PathBuf {
        let p = dir.path().join("in.csv");
        fs::write(&p, text).unwrap();
        p
    }

    fn read_err(text: &str) -> CsvErrorKind {
        let dir = tempfile::tempdir().unwrap();
        let p = write_text(&dir, text);
        let e = read_snapshot(&p).unwrap_err();
        assert_eq!(e.path, p);
        assert!(e.to_string().contains("in.csv"), "{e}");
        e.kind
    }

    #[test]
    fn header_by_dimension() {
        assert_eq!(snapshot_header(&sample(1, 2)), "id,x,vx,m,h,rho,u,p");
        assert_eq!(snapshot_header(&sample(2, 2)), "id,x,y,vx,vy,m,h,rho,u,p");
        let mut s = sample(3, 2);
        s.rho = None;
        s.p = None;
        s.h = None;
        assert_eq!(snapshot_header(&s), "id,x,y,z,vx,vy,vz,m,u");
    }

    #[test]
    fn round_trip_is_bitwise_with_meta() {
        let dir = tempfile::tempdir().unwrap();
        for dim in 1..=3 {
            let s = sample(dim, 40);
            let p = dir.path().join(format!("s{dim}.csv"));
            write_snapshot(&p, &s, MetaLine::Write).unwrap();
            assert_bitwise_eq(&read_snapshot(&p).unwrap(), &s);
        }
    }

    #[test]
    fn round_trip_without_meta_and_optional_columns() {
        let dir = tempfile::tempdir().unwrap();
        let mut s = sample(2, 7);
        s.h = None;
        s.rho = None;
        s.p = None;
        let p = dir.path().join("plain.csv");
        write_snapshot(&p, &s, MetaLine::Omit).unwrap();
        let text = fs::read_to_string(&p).unwrap();
        assert!(text.starts_with("id,x,y,vx,vy,m,u\n"), "{text}");
        let back = read_snapshot(&p).unwrap();
        assert_eq!(back.time, 0.0);
        assert_eq!(back.gamma, DEFAULT_GAMMA);
        assert_eq!(back.h, None);
        assert_eq!(
            (back.pos.clone(), back.u.clone()),
            (s.pos.clone(), s.u.clone())
        );
    }

    #[test]
    fn reader_is_lenient_about_layout() {
        let dir = tempfile::tempdir().unwrap();
        let p = write_text(
            &dir,
            "# any comment\r\n\r\n u , m, vx, x, id, rho\r\n1.5, 2, -1, 0.25, 7, 3\r\n\r\n",
        );
        let s = read_snapshot(&p).unwrap();
        assert_eq!(s.dim, 1);
        assert_eq!(s.id, vec![7]);
        assert_eq!(s.pos[0], vec![0.25]);
        assert_eq!(s.rho, Some(vec![3.0]));
        assert_eq!(s.h, None);
    }

    #[test]
    fn malformed_files_name_line_and_column() {
        let head = "id,x,y,vx,vy,m,u\n";
        match read_err(&format!("{head}1,0,0,0,0,1,1\n2,0,abc,0,0,1,1\n")) {
            CsvErrorKind::BadValue {
                line: 3,
                column,
                text,
                ..
            } => assert_eq!((column.as_str(), text.as_str()), ("y", "abc")),
            k => panic!("{k:?}"),
        }
        match read_err(&format!("{head}1,0,0,0,0,1\n")) {
            CsvErrorKind::ColumnCount {
                line: 2,
                expected: 7,
                found: 6,
            } => {}
            k => panic!("{k:?}"),
        }
        match read_err(&format!("{head}1,0,0,0,NaN,1,1\n")) {
            CsvErrorKind::BadValue {
                line: 2,
                column,
                reason: "is not finite",
                ..
            } => assert_eq!(column, "vy"),
            k => panic!("{k:?}"),
        }
        match read_err(&format!("{head}1,0,0,0,0,1,1\n-3,0,0,0,0,1,1\n")) {
            CsvErrorKind::BadValue {
                line: 3, column, ..
            } => assert_eq!(column, "id"),
            k => panic!("{k:?}"),
        }
        match read_err(&format!("{head}1,0,0,0,0,1,1\n2,0,0,0,0,0,1\n")) {
            CsvErrorKind::Invalid {
                line: Some(3),
                error:
                    SnapshotError::Value {
                        field: Field::Mass,
                        index: 1,
                        ..
                    },
            } => {}
            k => panic!("{k:?}"),
        }
        assert!(matches!(read_err(""), CsvErrorKind::NoHeader));
        assert!(matches!(
            read_err("id,x,vx,m\n"),
            CsvErrorKind::MissingColumn("u")
        ));
        assert!(matches!(
            read_err("id,x,y,vx,m,u\n"),
            CsvErrorKind::MissingColumn("vy")
        ));
        assert!(matches!(
            read_err("id,x,z,vx,vz,m,u\n"),
            CsvErrorKind::BadHeader { column: 3, .. }
        ));
        assert!(matches!(
            read_err("id,x,vx,m,u,temp\n"),
            CsvErrorKind::BadHeader { column: 6, .. }
        ));
        assert!(matches!(
            read_err("id,x,vx,m,u,x\n"),
            CsvErrorKind::BadHeader { column: 6, .. }
        ));
        assert!(matches!(
            read_err("# simd-sph dim=2 time=oops\nid,x,y,vx,vy,m,u\n"),
            CsvErrorKind::BadMeta { line: 1, .. }
        ));
        assert!(matches!(
            read_err("# simd-sph dim=3\nid,x,y,vx,vy,m,u\n"),
            CsvErrorKind::BadMeta { line: 2, .. }
        ));
        let dir = tempfile::tempdir().unwrap();
        let e = read_snapshot(&dir.path().join("missing.csv")).unwrap_err();
        assert!(matches!(e.kind, CsvErrorKind::Io(_)));
    }

    #[test]
    fn writer_rejects_bad_shape_and_keeps_old_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("s.csv");
        fs::write(&p, "precious").unwrap();
        let mut s = sample(2, 3);
        s.mass.pop();
        assert!(write_snapshot(&p, &s, MetaLine::Omit).is_err());
        assert_eq!(fs::read_to_string(&p).unwrap(), "precious");
        // NaN is written (post-mortem dumps) and rejected on reading.
        let mut s = sample(2, 3);
        s.u[2] = f64::NAN;
        write_snapshot(&p, &s, MetaLine::Omit).unwrap();
        match read_snapshot(&p).unwrap_err().kind {
            CsvErrorKind::BadValue {
                line: 4, column, ..
            } => assert_eq!(column, "u"),
            k => panic!("{k:?}"),
        }
    }

    /// A snapshot written in parts is the file written whole.
    #[test]
    fn parts_write_the_same_file() {
        let dir = tempfile::tempdir().unwrap();
        let whole = sample(2, 7);
        let part = |r: std::ops::Range<usize>| {
            let mut s = whole.clone();
            let cut = |v: &mut Vec<f64>| *v = v[r.clone()].to_vec();
            s.id = s.id[r.clone()].to_vec();
            for k in 0..2 {
                cut(&mut s.pos[k]);
                cut(&mut s.vel[k]);
            }
            cut(&mut s.mass);
            cut(&mut s.u);
            for o in [&mut s.h, &mut s.rho, &mut s.p].into_iter().flatten() {
                cut(o);
            }
            s
        };
        let (a, b) = (dir.path().join("a.csv"), dir.path().join("b.csv"));
        write_snapshot(&a, &whole, MetaLine::Write).unwrap();
        write_snapshot_parts(&b, &part(0..3), [part(3..5), part(5..7)], MetaLine::Write).unwrap();
        assert_eq!(
            fs::read_to_string(&a).unwrap(),
            fs::read_to_string(&b).unwrap()
        );
        // A part with other fields is refused and the file left as it was.
        let mut odd = part(3..7);
        odd.p = None;
        assert!(write_snapshot_parts(&b, &part(0..3), [odd], MetaLine::Write).is_err());
        assert_eq!(
            fs::read_to_string(&a).unwrap(),
            fs::read_to_string(&b).unwrap()
        );
    }

    #[test]
    fn diagnostics_write_append_read() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("diag.csv");
        let row = |i: usize| DiagnosticsRow {
            t: i as f64 * 0.1,
            dt: 0.1,
            mass: 1.0,
            momentum: [1e-17 * i as f64, -0.0, 3.0],
            ekin: 1.0 / 3.0,
            eth: 2.0,
            etot: 1.0 / 3.0 + 2.0,
            counts: Some(StepCounts {
                active: 7 * i as u64,
                updates: 100 + i as u64,
                bins: 1 + i as u64 % 2,
            }),
        };
        fs::write(&p, "old run").unwrap();
        let mut w = DiagnosticsWriter::create(&p, 2).unwrap();
        w.write_row(&row(0)).unwrap();
        w.write_row(&row(1)).unwrap();
        drop(w);
        let text = fs::read_to_string(&p).unwrap();
        assert!(
            text.starts_with("t,dt,mass,px,py,ekin,eth,etot,active,updates,bins\n"),
            "{text}"
        );
        assert_eq!(text.lines().count(), 3);

        // A torn last line from a killed run, then a restart.
        fs::write(&p, format!("{text}0.3,0.1")).unwrap();
        let mut w = DiagnosticsWriter::append(&p, 2).unwrap();
        w.write_row(&row(2)).unwrap();
        drop(w);
        let text = fs::read_to_string(&p).unwrap();
        assert!(text.ends_with('\n') && text.lines().count() == 5, "{text}");
        assert!(matches!(
            read_diagnostics(&p).unwrap_err().kind,
            CsvErrorKind::ColumnCount { line: 4, .. }
        ));

        let q = dir.path().join("diag3.csv");
        let mut w = DiagnosticsWriter::append(&q, 3).unwrap();
        for i in 0..3 {
            w.write_row(&row(i)).unwrap();
        }
        drop(w);
        let (dim, rows) = read_diagnostics(&q).unwrap();
        assert_eq!(dim, 3);
        assert_eq!(rows, (0..3).map(row).collect::<Vec<_>>());
        assert_eq!(rows[1].momentum[1].to_bits(), (-0.0f64).to_bits());

        assert!(DiagnosticsWriter::append(&q, 2).is_err());
        assert!(DiagnosticsWriter::create(&q, 0).is_err());

        // A row without counts leaves their cells empty and reads back so.
        let mut w = DiagnosticsWriter::append(&q, 3).unwrap();
        w.write_row(&DiagnosticsRow {
            counts: None,
            ..row(3)
        })
        .unwrap();
        drop(w);
        let back = read_diagnostics_file(&q).unwrap();
        assert!(back.counts);
        assert_eq!(back.rows[3].counts, None);
        assert_eq!(back.rows[2], row(2));
        // A count that is not a whole number is named.
        let text = fs::read_to_string(&q)
            .unwrap()
            .replace(",14,102,", ",1.5,102,");
        fs::write(&q, text).unwrap();
        let e = read_diagnostics(&q).unwrap_err().to_string();
        assert!(e.contains("'active': '1.5'"), "{e}");
    }

    /// Files from before the count columns read (rows without counts) and
    /// are continued in their own layout.
    #[test]
    fn diagnostics_without_counts() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("old.csv");
        fs::write(&p, "t,dt,mass,px,ekin,eth,etot\n0,0,1,0,0,1,1\n").unwrap();
        let d = read_diagnostics_file(&p).unwrap();
        assert_eq!((d.dim, d.counts, d.rows.len()), (1, false, 1));
        assert_eq!(d.rows[0].counts, None);
        let mut w = DiagnosticsWriter::append(&p, 1).unwrap();
        assert!(!w.has_counts());
        let mut r = d.rows[0];
        r.t = 0.5;
        r.counts = Some(StepCounts::default());
        w.write_row(&r).unwrap();
        drop(w);
        assert_eq!(
            fs::read_to_string(&p).unwrap(),
            "t,dt,mass,px,ekin,eth,etot\n0,0,1,0,0,1,1\n0.5,0,1,0,0,1,1\n"
        );
        let w = DiagnosticsWriter::create_layout(&p, 1, false).unwrap();
        drop(w);
        assert_eq!(
            fs::read_to_string(&p).unwrap(),
            "t,dt,mass,px,ekin,eth,etot\n"
        );
    }
}
