//! PNG pictures: colour maps of gridded fields and 2x2 profile plots.
//!
//! Pure Rust (the `png` crate and the `font8x8` bitmap font), so that
//! pictures can be made on any machine, CI included, without system
//! fonts or graphics libraries.

mod map;
mod profiles;
mod viridis;

pub use map::render_map;
pub use profiles::{plot_profiles, Curve, Panel};

use std::fmt;
use std::io::{self, Write};
use std::path::{Path, PathBuf};

use crate::atomic;

#[derive(Debug)]
pub struct PictureError {
    pub path: PathBuf,
    pub kind: PictureErrorKind,
}

#[derive(Debug)]
pub enum PictureErrorKind {
    Io(io::Error),
    /// The PNG encoder failed.
    Encode(String),
    /// `nx` or `ny` is zero.
    EmptyGrid {
        nx: usize,
        ny: usize,
    },
    /// `grid.len()` is not `nx * ny`.
    GridLength {
        expected: usize,
        found: usize,
    },
    /// The extent is not finite or not increasing.
    BadExtent([f64; 4]),
    /// A log map of a grid without any positive finite value.
    NoPositiveValues,
    /// `plot_profiles` takes 1 to 4 panels.
    PanelCount(usize),
    /// A panel's x and y (or its curve's) differ in length.
    SeriesLength {
        panel: usize,
        series: &'static str,
        x: usize,
        y: usize,
    },
}

impl fmt::Display for PictureError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let p = self.path.display();
        match &self.kind {
            PictureErrorKind::Io(e) => write!(f, "{p}: {e}"),
            PictureErrorKind::Encode(e) => write!(f, "{p}: PNG encoding failed: {e}"),
            PictureErrorKind::EmptyGrid { nx, ny } => write!(f, "{p}: empty grid {nx} x {ny}"),
            PictureErrorKind::GridLength { expected, found } => {
                write!(f, "{p}: grid has {found} values, nx * ny = {expected}")
            }
            PictureErrorKind::BadExtent(e) => write!(
                f,
                "{p}: extent {e:?} must be finite with xmin < xmax and ymin < ymax"
            ),
            PictureErrorKind::NoPositiveValues => {
                write!(f, "{p}: log scale, but no cell is positive and finite")
            }
            PictureErrorKind::PanelCount(n) => write!(f, "{p}: {n} panels, need 1 to 4"),
            PictureErrorKind::SeriesLength {
                panel,
                series,
                x,
                y,
            } => write!(f, "{p}: panel {panel} {series}: {x} x values, {y} y values"),
        }
    }
}

impl std::error::Error for PictureError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match &self.kind {
            PictureErrorKind::Io(e) => Some(e),
            _ => None,
        }
    }
}

pub(crate) type Rgb = [u8; 3];
pub(crate) const WHITE: Rgb = [255, 255, 255];
pub(crate) const BLACK: Rgb = [0, 0, 0];
/// NaN cells in maps; grid lines in plots use a lighter grey.
pub(crate) const GREY: Rgb = [128, 128, 128];

/// Width and height in pixels of one character of the 8x8 font at scale 1.
pub(crate) const GLYPH: i64 = 8;

/// An RGB raster with clipped drawing primitives (everything outside is
/// silently dropped, so callers need no bounds checks).
pub(crate) struct Canvas {
    pub(crate) width: usize,
    pub(crate) height: usize,
    pixels: Vec<Rgb>,
}

impl Canvas {
    pub(crate) fn new(width: usize, height: usize) -> Canvas {
        Canvas {
            width,
            height,
            pixels: vec![WHITE; width * height],
        }
    }

    pub(crate) fn set(&mut self, x: i64, y: i64, c: Rgb) {
        if x >= 0 && y >= 0 && (x as usize) < self.width && (y as usize) < self.height {
            self.pixels[y as usize * self.width + x as usize] = c;
        }
    }

    #[cfg(test)]
    pub(crate) fn get(&self, x: usize, y: usize) -> Rgb {
        self.pixels[y * self.width + x]
    }

    /// Filled rectangle, `x0..x1` by `y0..y1` (end exclusive).
    pub(crate) fn fill(&mut self, x0: i64, y0: i64, x1: i64, y1: i64, c: Rgb) {
        for y in y0.max(0)..y1.min(self.height as i64) {
            for x in x0.max(0)..x1.min(self.width as i64) {
                self.set(x, y, c);
            }
        }
    }

    /// One-pixel outline just outside the rectangle `x0..x1` by `y0..y1`.
    pub(crate) fn frame(&mut self, x0: i64, y0: i64, x1: i64, y1: i64, c: Rgb) {
        self.fill(x0 - 1, y0 - 1, x1 + 1, y0, c);
        self.fill(x0 - 1, y1, x1 + 1, y1 + 1, c);
        self.fill(x0 - 1, y0, x0, y1, c);
        self.fill(x1, y0, x1 + 1, y1, c);
    }

    /// Line from (x0, y0) to (x1, y1), `width` pixels thick, drawn only
    /// inside `clip` = (x0, y0, x1, y1) end-exclusive.
    pub(crate) fn line(
        &mut self,
        (ax, ay): (f64, f64),
        (bx, by): (f64, f64),
        width: i64,
        clip: (i64, i64, i64, i64),
        c: Rgb,
    ) {
        let steps = (bx - ax).abs().max((by - ay).abs()).ceil().min(1e5) as i64;
        let steps = steps.max(1);
        let r0 = -(width - 1) / 2;
        for s in 0..=steps {
            let t = s as f64 / steps as f64;
            let x = (ax + (bx - ax) * t).round();
            let y = (ay + (by - ay) * t).round();
            if !x.is_finite() || !y.is_finite() {
                continue;
            }
            let (x, y) = (x as i64, y as i64);
            for dy in r0..r0 + width {
                for dx in r0..r0 + width {
                    let (px, py) = (x + dx, y + dy);
                    if px >= clip.0 && px < clip.2 && py >= clip.1 && py < clip.3 {
                        self.set(px, py, c);
                    }
                }
            }
        }
    }

    /// Text with its top-left corner at (x, y), each font pixel drawn as a
    /// `scale` x `scale` block. Characters outside ASCII and Greek are
    /// drawn as '?'.
    pub(crate) fn text(&mut self, x: i64, y: i64, text: &str, scale: i64, c: Rgb) {
        for (n, ch) in text.chars().enumerate() {
            let g = glyph(ch);
            let cx = x + n as i64 * GLYPH * scale;
            for (row, bits) in g.iter().enumerate() {
                for col in 0..8 {
                    if bits & (1 << col) != 0 {
                        let px = cx + col as i64 * scale;
                        let py = y + row as i64 * scale;
                        self.fill(px, py, px + scale, py + scale, c);
                    }
                }
            }
        }
    }

    /// Text turned 90 degrees counter-clockwise (reading bottom to top),
    /// with the bottom-left of its first character at (x, y).
    pub(crate) fn text_up(&mut self, x: i64, y: i64, text: &str, c: Rgb) {
        for (n, ch) in text.chars().enumerate() {
            let g = glyph(ch);
            let base = y - n as i64 * GLYPH;
            for (row, bits) in g.iter().enumerate() {
                for col in 0..8 {
                    if bits & (1 << col) != 0 {
                        self.set(x + row as i64, base - col as i64, c);
                    }
                }
            }
        }
    }

    /// Encodes as 8-bit RGB PNG; an existing file is replaced only once
    /// the new one is complete.
    pub(crate) fn save_png(&self, path: &Path) -> Result<(), PictureError> {
        let err = |kind| PictureError {
            path: path.to_path_buf(),
            kind,
        };
        let io_err = |e| err(PictureErrorKind::Io(e));
        let data: Vec<u8> = self.pixels.iter().flatten().copied().collect();
        atomic::replace_streaming(path, io_err, |w| {
            let encode = |e: png::EncodingError| match e {
                png::EncodingError::IoError(e) => err(PictureErrorKind::Io(e)),
                other => err(PictureErrorKind::Encode(other.to_string())),
            };
            let mut enc = png::Encoder::new(&mut *w, self.width as u32, self.height as u32);
            enc.set_color(png::ColorType::Rgb);
            enc.set_depth(png::BitDepth::Eight);
            let mut writer = enc.write_header().map_err(encode)?;
            writer.write_image_data(&data).map_err(encode)?;
            writer.finish().map_err(encode)?;
            w.flush().map_err(io_err)
        })
    }
}

/// Width in pixels of `text` at `scale`.
pub(crate) fn text_width(text: &str, scale: i64) -> i64 {
    text.chars().count() as i64 * GLYPH * scale
}

fn glyph(ch: char) -> [u8; 8] {
    use font8x8::legacy::{BASIC_LEGACY, GREEK_LEGACY};
    let cp = ch as usize;
    match cp {
        0x20..=0x7e => BASIC_LEGACY[cp],
        0x390..=0x3c9 => GREEK_LEGACY[cp - 0x390],
        _ => BASIC_LEGACY[b'?' as usize],
    }
}

/// A tick or colorbar label: short, and exact enough to read off a value
/// (4 significant digits, exponent form for very large or small numbers).
pub(crate) fn format_value(v: f64) -> String {
    if !v.is_finite() {
        return format!("{v}");
    }
    let a = v.abs();
    if a == 0.0 {
        return "0".to_string();
    }
    if !(1e-3..1e5).contains(&a) {
        let s = format!("{v:.3e}");
        // 1.500e-4 -> 1.5e-4
        if let Some((m, e)) = s.split_once('e') {
            let m = if m.contains('.') {
                m.trim_end_matches('0').trim_end_matches('.')
            } else {
                m
            };
            return format!("{m}e{e}");
        }
        return s;
    }
    let decimals = (3 - a.log10().floor() as i64).clamp(0, 6) as usize;
    let s = format!("{v:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// Tick positions for `lo..=hi`: about `target` ticks at 1, 2 or 5 times
/// a power of ten, so that labels are round numbers.
pub(crate) fn nice_ticks(lo: f64, hi: f64, target: usize) -> Vec<f64> {
    if !(lo.is_finite() && hi.is_finite() && hi > lo && (hi - lo).is_finite()) {
        return Vec::new();
    }
    let raw = (hi - lo) / target.max(1) as f64;
    let exp = raw.log10().floor() as i32;
    let mag = 10f64.powi(exp);
    // The round step nearest to the raw one (on a log scale).
    let m = [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .min_by(|a, b| {
            let da = (a * mag / raw).ln().abs();
            let db = (b * mag / raw).ln().abs();
            da.total_cmp(&db)
        })
        .unwrap_or(1.0);
    let step = m * mag;
    // k * m / 10^-exp rather than k * step: dividing by an exact power of
    // ten gives 0.6, where 3 * 0.2 gives 0.6000000000000001.
    let at = |k: i64| {
        if exp < 0 {
            k as f64 * m / 10f64.powi(-exp)
        } else {
            k as f64 * step
        }
    };
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    (first..=last.min(first + 50))
        .map(at)
        .filter(|t| (lo..=hi).contains(t))
        .map(|t| if t == 0.0 { 0.0 } else { t })
        .collect()
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// Decodes a PNG written by this module: (width, height, RGB rows).
    pub(crate) fn decode(path: &Path) -> (usize, usize, Vec<Rgb>) {
        let file = std::io::BufReader::new(std::fs::File::open(path).unwrap());
        let mut reader = png::Decoder::new(file).read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buf).unwrap();
        assert_eq!(info.color_type, png::ColorType::Rgb);
        assert_eq!(info.bit_depth, png::BitDepth::Eight);
        let px = buf[..info.buffer_size()]
            .chunks(3)
            .map(|c| [c[0], c[1], c[2]])
            .collect();
        (info.width as usize, info.height as usize, px)
    }

    #[test]
    fn value_labels_are_short_and_readable() {
        assert_eq!(format_value(0.0), "0");
        assert_eq!(format_value(1.0), "1");
        assert_eq!(format_value(0.125), "0.125");
        assert_eq!(format_value(-2.5), "-2.5");
        assert_eq!(format_value(1234.5678), "1235");
        assert_eq!(format_value(1.0 / 3.0), "0.3333");
        assert_eq!(format_value(1.5e-4), "1.5e-4");
        assert_eq!(format_value(2e7), "2e7");
    }

    #[test]
    fn ticks_are_round_and_inside() {
        assert_eq!(nice_ticks(0.0, 1.0, 5), vec![0.0, 0.2, 0.4, 0.6, 0.8, 1.0]);
        assert_eq!(
            nice_ticks(-0.05, 1.05, 5),
            vec![0.0, 0.2, 0.4, 0.6, 0.8, 1.0]
        );
        assert_eq!(nice_ticks(0.13, 0.37, 4), vec![0.15, 0.2, 0.25, 0.3, 0.35]);
        assert!(nice_ticks(1.0, 1.0, 5).is_empty());
        assert!(nice_ticks(0.0, f64::NAN, 5).is_empty());
        let t = nice_ticks(-1e-3, 2e-3, 5);
        assert!(t.contains(&0.0) && t.iter().all(|v| (-1e-3..=2e-3).contains(v)));
    }

    #[test]
    fn text_draws_inside_its_box() {
        let mut c = Canvas::new(40, 20);
        c.text(2, 3, "A?", 1, BLACK);
        c.text_up(30, 18, "x", BLACK);
        c.text(-100, -100, "clipped", 3, BLACK);
        let mut n = 0;
        for y in 0..20 {
            for x in 0..40 {
                if c.get(x, y) == BLACK {
                    n += 1;
                    let horizontal = (2..18).contains(&x) && (3..11).contains(&y);
                    let vertical = (30..38).contains(&x) && (11..19).contains(&y);
                    assert!(horizontal || vertical, "stray pixel at {x},{y}");
                }
            }
        }
        assert!(n > 10);
    }
}
