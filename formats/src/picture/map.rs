//! Colour maps of a field on a regular grid.

use std::path::Path;

use super::viridis::VIRIDIS;
use super::{
    format_value, text_width, Canvas, PictureError, PictureErrorKind, Rgb, BLACK, GLYPH, GREY,
};

/// Long side of the map area in pixels; the short side follows the
/// extent's aspect ratio (at least [`MIN_SIDE`]).
const LONG_SIDE: f64 = 480.0;
const MIN_SIDE: f64 = 24.0;
const BAR_GAP: i64 = 24;
const BAR_WIDTH: i64 = 20;
const TOP: i64 = 40;
const BOTTOM: i64 = 34;

/// Where the parts of a map picture are (pixel rectangles, end-exclusive).
#[derive(Clone, Copy, Debug)]
pub(crate) struct MapLayout {
    pub(crate) width: usize,
    pub(crate) height: usize,
    pub(crate) map: (i64, i64, i64, i64),
    pub(crate) bar: (i64, i64, i64, i64),
}

/// The colour scale after log and clamping: colour = f(lo..hi).
struct Scale {
    /// None when no cell has a finite value.
    range: Option<(f64, f64)>,
    log: bool,
}

impl Scale {
    fn new(grid: &[f64], log: bool) -> Result<Scale, PictureErrorKind> {
        let mut lo = f64::INFINITY;
        let mut hi = f64::NEG_INFINITY;
        for &v in grid.iter().filter(|v| v.is_finite() && (!log || **v > 0.0)) {
            lo = lo.min(v);
            hi = hi.max(v);
        }
        if log && grid.iter().any(|v| v.is_finite()) && !lo.is_finite() {
            return Err(PictureErrorKind::NoPositiveValues);
        }
        let range = lo.is_finite().then(|| {
            if log {
                (lo.log10(), hi.log10())
            } else {
                (lo, hi)
            }
        });
        Ok(Scale { range, log })
    }

    /// Colour of one cell; non-finite cells are grey, and on a log scale
    /// non-positive ones take the lowest colour.
    fn colour(&self, v: f64) -> Rgb {
        let Some((lo, hi)) = self.range else {
            return GREY;
        };
        if !v.is_finite() {
            return GREY;
        }
        let s = if self.log {
            if v > 0.0 {
                v.log10()
            } else {
                lo
            }
        } else {
            v
        };
        let t = if hi > lo { (s - lo) / (hi - lo) } else { 0.5 };
        VIRIDIS[(t.clamp(0.0, 1.0) * 255.0).round() as usize]
    }

    /// Labels for the top and bottom of the colorbar, in data units.
    fn labels(&self) -> (String, String) {
        match self.range {
            None => ("no data".into(), "no data".into()),
            Some((lo, hi)) if self.log => {
                (format_value(10f64.powf(hi)), format_value(10f64.powf(lo)))
            }
            Some((lo, hi)) => (format_value(hi), format_value(lo)),
        }
    }
}

fn check(grid: &[f64], nx: usize, ny: usize, extent: [f64; 4]) -> Result<(), PictureErrorKind> {
    if nx == 0 || ny == 0 {
        return Err(PictureErrorKind::EmptyGrid { nx, ny });
    }
    let expected = nx.saturating_mul(ny);
    if grid.len() != expected {
        return Err(PictureErrorKind::GridLength {
            expected,
            found: grid.len(),
        });
    }
    let [x0, x1, y0, y1] = extent;
    let ok = extent.iter().all(|v| v.is_finite()) && x1 > x0 && y1 > y0 && (x1 - x0).is_finite();
    if !ok || !(y1 - y0).is_finite() {
        return Err(PictureErrorKind::BadExtent(extent));
    }
    Ok(())
}

/// Draws the map picture; separate from the PNG step for tests.
pub(crate) fn draw_map(
    grid: &[f64],
    nx: usize,
    ny: usize,
    extent: [f64; 4],
    log: bool,
    label: &str,
) -> Result<(Canvas, MapLayout), PictureErrorKind> {
    check(grid, nx, ny, extent)?;
    let scale = Scale::new(grid, log)?;
    let [x0, x1, y0, y1] = extent;

    let aspect = (x1 - x0) / (y1 - y0);
    let (mw, mh) = if aspect >= 1.0 {
        (LONG_SIDE, (LONG_SIDE / aspect).max(MIN_SIDE))
    } else {
        ((LONG_SIDE * aspect).max(MIN_SIDE), LONG_SIDE)
    };
    let (mw, mh) = (mw.round() as i64, mh.round() as i64);

    let (ylo, yhi) = (format_value(y0), format_value(y1));
    let left = 14 + text_width(&ylo, 1).max(text_width(&yhi, 1));
    let map = (left, TOP, left + mw, TOP + mh);
    let bar = (map.2 + BAR_GAP, TOP, map.2 + BAR_GAP + BAR_WIDTH, TOP + mh);
    let (top_label, bottom_label) = scale.labels();
    let right = bar.2 + 8 + text_width(&top_label, 1).max(text_width(&bottom_label, 1)) + 12;
    let title = if log {
        format!("{label} (log scale)")
    } else {
        label.to_string()
    };
    let title_scale = if text_width(&title, 2) <= right - 20 {
        2
    } else {
        1
    };
    let width = right.max(text_width(&title, title_scale) + 20);
    let height = TOP + mh + BOTTOM;
    let layout = MapLayout {
        width: width as usize,
        height: height as usize,
        map,
        bar,
    };
    let mut c = Canvas::new(layout.width, layout.height);
    let MapLayout { map, bar, .. } = layout;

    // Nearest-cell sampling: row 0 of the grid is the bottom (y up).
    for py in 0..mh {
        let j = ny - 1 - (((py as f64 + 0.5) / mh as f64 * ny as f64) as usize).min(ny - 1);
        for px in 0..mw {
            let i = (((px as f64 + 0.5) / mw as f64 * nx as f64) as usize).min(nx - 1);
            c.set(map.0 + px, map.1 + py, scale.colour(grid[j * nx + i]));
        }
    }
    c.frame(map.0, map.1, map.2, map.3, BLACK);

    // Axis labels at the corners of the extent.
    let (xlo, xhi) = (format_value(x0), format_value(x1));
    let ty = map.3 + 8;
    c.text(map.0, ty, &xlo, 1, BLACK);
    c.text(map.2 - text_width(&xhi, 1), ty, &xhi, 1, BLACK);
    c.text(map.0 - 6 - text_width(&yhi, 1), map.1, &yhi, 1, BLACK);
    c.text(
        map.0 - 6 - text_width(&ylo, 1),
        map.3 - GLYPH,
        &ylo,
        1,
        BLACK,
    );

    // Colorbar: top = maximum.
    for py in 0..mh {
        let t = 1.0 - py as f64 / (mh - 1).max(1) as f64;
        let colour = if scale.range.is_some() {
            VIRIDIS[(t * 255.0).round() as usize]
        } else {
            GREY
        };
        c.fill(bar.0, bar.1 + py, bar.2, bar.1 + py + 1, colour);
    }
    c.frame(bar.0, bar.1, bar.2, bar.3, BLACK);
    for y in [bar.1, bar.3 - 1] {
        c.fill(bar.2, y, bar.2 + 4, y + 1, BLACK);
    }
    c.text(bar.2 + 8, bar.1, &top_label, 1, BLACK);
    c.text(bar.2 + 8, bar.3 - GLYPH, &bottom_label, 1, BLACK);

    let tx = (width - text_width(&title, title_scale)) / 2;
    c.text(tx, 10, &title, title_scale, BLACK);
    Ok((c, layout))
}

/// Writes a field already interpolated onto a regular grid as a PNG.
///
/// `grid` is row-major with row 0 at the bottom (y up), `nx` columns by
/// `ny` rows covering `extent = [xmin, xmax, ymin, ymax]`. Colours are
/// viridis over the finite range of the data, with a colorbar labelled
/// with the minimum and maximum and `label` as the title. A constant
/// field is drawn in the middle colour, NaN/infinite cells in grey. With
/// `log`, colours follow log10 of the values and the colorbar is labelled
/// in data units; non-positive cells are clamped to the smallest positive
/// value (so empty regions of a density map read as the lowest colour),
/// and a grid with no positive value at all is an error.
pub fn render_map(
    grid: &[f64],
    nx: usize,
    ny: usize,
    extent: [f64; 4],
    log: bool,
    label: &str,
    path: &Path,
) -> Result<(), PictureError> {
    let (canvas, _) = draw_map(grid, nx, ny, extent, log, label).map_err(|kind| PictureError {
        path: path.to_path_buf(),
        kind,
    })?;
    canvas.save_png(path)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::picture::tests::decode;

    fn gauss_grid(nx: usize, ny: usize, cx: f64, cy: f64) -> Vec<f64> {
        let mut g = Vec::with_capacity(nx * ny);
        for j in 0..ny {
            for i in 0..nx {
                let x = (i as f64 + 0.5) / nx as f64 * 2.0;
                let y = (j as f64 + 0.5) / ny as f64;
                g.push((-((x - cx).powi(2) + (y - cy).powi(2)) * 20.0).exp());
            }
        }
        g
    }

    fn brightness(c: Rgb) -> u32 {
        c.iter().map(|&v| u32::from(v)).sum()
    }

    #[test]
    fn brightest_pixel_is_where_the_field_peaks() {
        // Extent 2 x 1: the map is twice as wide as high; y is up.
        let (nx, ny) = (80, 40);
        let g = gauss_grid(nx, ny, 1.5, 0.25);
        let (c, l) = draw_map(&g, nx, ny, [0.0, 2.0, 0.0, 1.0], false, "rho").unwrap();
        let (w, h) = (l.map.2 - l.map.0, l.map.3 - l.map.1);
        assert_eq!((w, h), (480, 240));
        let mut best = (0, 0, 0);
        for y in l.map.1..l.map.3 {
            for x in l.map.0..l.map.2 {
                let b = brightness(c.get(x as usize, y as usize));
                if b > best.0 {
                    best = (b, x, y);
                }
            }
        }
        let fx = (best.1 - l.map.0) as f64 / w as f64 * 2.0;
        let fy = 1.0 - (best.2 - l.map.1) as f64 / h as f64;
        assert!(
            (fx - 1.5).abs() < 0.05 && (fy - 0.25).abs() < 0.05,
            "{fx},{fy}"
        );
        assert_eq!(c.get(best.1 as usize, best.2 as usize), VIRIDIS[255]);

        // Colorbar: yellow on top, purple at the bottom, framed.
        let bx = ((l.bar.0 + l.bar.2) / 2) as usize;
        assert_eq!(c.get(bx, l.bar.1 as usize), VIRIDIS[255]);
        assert_eq!(c.get(bx, l.bar.3 as usize - 1), VIRIDIS[0]);
        assert_eq!(c.get(bx, l.bar.1 as usize - 1), BLACK);
        // Labels beside the bar and a title above the map.
        let dark_in = |x0: i64, y0: i64, x1: i64, y1: i64| {
            (y0..y1).any(|y| (x0..x1).any(|x| c.get(x as usize, y as usize) == BLACK))
        };
        assert!(dark_in(l.bar.2 + 6, l.bar.1, l.width as i64, l.bar.1 + 8));
        assert!(dark_in(l.bar.2 + 6, l.bar.3 - 8, l.width as i64, l.bar.3));
        assert!(dark_in(0, 0, l.width as i64, l.map.1 - 2));
    }

    #[test]
    fn png_decodes_with_the_layout_size() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("map.png");
        let g = gauss_grid(16, 16, 1.0, 0.5);
        render_map(&g, 16, 16, [0.0, 1.0, 0.0, 1.0], false, "density", &p).unwrap();
        let (_, l) = draw_map(&g, 16, 16, [0.0, 1.0, 0.0, 1.0], false, "density").unwrap();
        let (w, h, px) = decode(&p);
        assert_eq!((w, h), (l.width, l.height));
        assert_eq!(px.len(), w * h);
    }

    #[test]
    fn constant_nan_and_empty_fields() {
        let mut g = vec![2.0; 100];
        g[0] = f64::NAN; // bottom-left cell
        let (c, l) = draw_map(&g, 10, 10, [0.0, 1.0, 0.0, 1.0], false, "u").unwrap();
        let (x0, y1) = (l.map.0 as usize, l.map.3 as usize);
        assert_eq!(c.get(x0 + 2, y1 - 2), GREY);
        assert_eq!(c.get(x0 + 200, y1 - 200), VIRIDIS[128]);

        let g = vec![f64::NAN; 4];
        let (c, l) = draw_map(&g, 2, 2, [0.0, 1.0, 0.0, 1.0], false, "u").unwrap();
        assert_eq!(c.get(l.map.0 as usize + 5, l.map.1 as usize + 5), GREY);
    }

    #[test]
    fn log_scale_clamps_non_positive_cells() {
        let g = vec![0.0, 1.0, 10.0, 100.0, -5.0, 1000.0];
        let (c, l) = draw_map(&g, 6, 1, [0.0, 6.0, 0.0, 1.0], true, "rho").unwrap();
        let y = (l.map.1 + 2) as usize;
        let cell = |i: usize| c.get(l.map.0 as usize + i * 80 + 40, y);
        assert_eq!(cell(0), VIRIDIS[0]);
        assert_eq!(cell(1), VIRIDIS[0]);
        assert_eq!(cell(2), VIRIDIS[85]);
        assert_eq!(cell(4), VIRIDIS[0]);
        assert_eq!(cell(5), VIRIDIS[255]);
        assert!(matches!(
            draw_map(&[0.0, -1.0], 2, 1, [0.0, 1.0, 0.0, 1.0], true, "rho"),
            Err(PictureErrorKind::NoPositiveValues)
        ));
    }

    #[test]
    fn bad_input_is_an_error_and_writes_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("m.png");
        let e = [0.0, 1.0, 0.0, 1.0];
        let err = |g: &[f64], nx, ny, e| render_map(g, nx, ny, e, false, "x", &p).unwrap_err().kind;
        assert!(matches!(
            err(&[], 0, 3, e),
            PictureErrorKind::EmptyGrid { .. }
        ));
        assert!(matches!(
            err(&[1.0; 5], 2, 3, e),
            PictureErrorKind::GridLength {
                expected: 6,
                found: 5
            }
        ));
        assert!(matches!(
            err(&[1.0; 4], 2, 2, [0.0, 0.0, 0.0, 1.0]),
            PictureErrorKind::BadExtent(_)
        ));
        assert!(matches!(
            err(&[1.0; 4], 2, 2, [0.0, f64::NAN, 0.0, 1.0]),
            PictureErrorKind::BadExtent(_)
        ));
        assert!(matches!(
            err(&[1.0; 4], usize::MAX, 2, e),
            PictureErrorKind::GridLength { .. }
        ));
        assert!(!p.exists());
    }

    #[test]
    fn extreme_aspect_keeps_a_visible_map() {
        let (_, l) = draw_map(&[1.0, 2.0], 2, 1, [0.0, 1000.0, 0.0, 1.0], false, "x").unwrap();
        assert_eq!(l.map.2 - l.map.0, 480);
        assert_eq!(l.map.3 - l.map.1, MIN_SIDE as i64);
    }
}
