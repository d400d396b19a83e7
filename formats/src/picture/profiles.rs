//! Profile plots: particle values against x or r, 2x2 panels.

use std::path::Path;

use super::{
    format_value, nice_ticks, text_width, Canvas, PictureError, PictureErrorKind, Rgb, BLACK,
    GLYPH, WHITE,
};

/// Particle values against a coordinate, as dots.
#[derive(Clone, Copy, Debug)]
pub struct Panel<'a> {
    pub title: &'a str,
    pub x_label: &'a str,
    pub y_label: &'a str,
    pub x: &'a [f64],
    pub y: &'a [f64],
    /// Reference solution drawn as a line over the dots.
    pub exact: Option<Curve<'a>>,
}

/// A polyline through `(x[i], y[i])` in the given order (a jump such as a
/// shock is just a steep segment); named in the legend by `label`.
#[derive(Clone, Copy, Debug)]
pub struct Curve<'a> {
    pub x: &'a [f64],
    pub y: &'a [f64],
    pub label: &'a str,
}

pub(crate) const DOT: Rgb = [31, 119, 180];
pub(crate) const LINE: Rgb = [214, 39, 40];
const GRID: Rgb = [225, 225, 225];
const PANEL_W: i64 = 500;
const PANEL_H: i64 = 380;
const LEFT: i64 = 92;
const RIGHT: i64 = 20;
const TOP: i64 = 36;
const BOTTOM: i64 = 46;
const POINTS_LABEL: &str = "particles";

/// Where one panel's axes box is and which data ranges it shows.
#[derive(Clone, Copy, Debug)]
pub(crate) struct PanelLayout {
    /// Axes box in pixels, end-exclusive.
    pub(crate) frame: (i64, i64, i64, i64),
    pub(crate) x_range: (f64, f64),
    pub(crate) y_range: (f64, f64),
    /// Legend box, end-exclusive.
    pub(crate) legend: (i64, i64, i64, i64),
}

impl PanelLayout {
    pub(crate) fn pixel_of(&self, x: f64, y: f64) -> (f64, f64) {
        let (x0, y0, x1, y1) = self.frame;
        let (xl, xh) = self.x_range;
        let (yl, yh) = self.y_range;
        (
            x0 as f64 + (x - xl) / (xh - xl) * (x1 - x0 - 1) as f64,
            (y1 - 1) as f64 - (y - yl) / (yh - yl) * (y1 - y0 - 1) as f64,
        )
    }
}

/// The finite range of `values`, padded by 5% so that no dot sits on the
/// frame; a single value gets a symmetric range around it.
fn padded_range<'a>(values: impl Iterator<Item = &'a f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for &v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let span = hi - lo;
    if span > 0.0 && span.is_finite() {
        (lo - 0.05 * span, hi + 0.05 * span)
    } else if span.is_finite() {
        let d = if lo == 0.0 { 1.0 } else { 0.1 * lo.abs() };
        (lo - d, hi + d)
    } else {
        // Values near +-f64::MAX: the span overflows; do without padding.
        (lo, hi)
    }
}

fn check(panels: &[Panel<'_>]) -> Result<(), PictureErrorKind> {
    if panels.is_empty() || panels.len() > 4 {
        return Err(PictureErrorKind::PanelCount(panels.len()));
    }
    for (i, p) in panels.iter().enumerate() {
        let mut series = vec![("particles", p.x, p.y)];
        if let Some(c) = &p.exact {
            series.push(("exact curve", c.x, c.y));
        }
        for (name, x, y) in series {
            if x.len() != y.len() {
                return Err(PictureErrorKind::SeriesLength {
                    panel: i,
                    series: name,
                    x: x.len(),
                    y: y.len(),
                });
            }
        }
    }
    Ok(())
}

fn draw_panel(c: &mut Canvas, p: &Panel<'_>, ox: i64, oy: i64) -> PanelLayout {
    let frame = (
        ox + LEFT,
        oy + TOP,
        ox + PANEL_W - RIGHT,
        oy + PANEL_H - BOTTOM,
    );
    let (x0, y0, x1, y1) = frame;
    let exact_x = p.exact.map(|e| e.x).unwrap_or(&[]);
    let exact_y = p.exact.map(|e| e.y).unwrap_or(&[]);
    let mut layout = PanelLayout {
        frame,
        x_range: padded_range(p.x.iter().chain(exact_x)),
        y_range: padded_range(p.y.iter().chain(exact_y)),
        legend: (0, 0, 0, 0),
    };
    let clip = (x0, y0, x1, y1);

    // Grid lines and tick labels.
    for t in nice_ticks(layout.x_range.0, layout.x_range.1, 5) {
        let (px, _) = layout.pixel_of(t, 0.0);
        let px = px.round() as i64;
        c.fill(px, y0, px + 1, y1, GRID);
        c.fill(px, y1, px + 1, y1 + 5, BLACK);
        let s = format_value(t);
        c.text(px - text_width(&s, 1) / 2, y1 + 8, &s, 1, BLACK);
    }
    for t in nice_ticks(layout.y_range.0, layout.y_range.1, 5) {
        let (_, py) = layout.pixel_of(0.0, t);
        let py = py.round() as i64;
        c.fill(x0, py, x1, py + 1, GRID);
        c.fill(x0 - 5, py, x0, py + 1, BLACK);
        let s = format_value(t);
        c.text(x0 - 8 - text_width(&s, 1), py - GLYPH / 2, &s, 1, BLACK);
    }

    let mut dots = Vec::with_capacity(p.x.len());
    for (&x, &y) in p.x.iter().zip(p.y) {
        if x.is_finite() && y.is_finite() {
            let (px, py) = layout.pixel_of(x, y);
            let (px, py) = (px.round() as i64, py.round() as i64);
            dots.push((px, py));
            for dy in -1..=1 {
                for dx in -1..=1 {
                    let (qx, qy) = (px + dx, py + dy);
                    if qx >= x0 && qx < x1 && qy >= y0 && qy < y1 {
                        c.set(qx, qy, DOT);
                    }
                }
            }
        }
    }
    if let Some(e) = &p.exact {
        let pts: Vec<(f64, f64)> =
            e.x.iter()
                .zip(e.y)
                .map(|(&x, &y)| layout.pixel_of(x, y))
                .collect();
        for w in pts.windows(2) {
            // A NaN point breaks the line instead of joining across it.
            if w.iter().all(|(x, y)| x.is_finite() && y.is_finite()) {
                c.line(w[0], w[1], 2, clip, LINE);
            }
        }
        if let [only] = pts[..] {
            c.line(only, only, 3, clip, LINE);
        }
    }
    c.frame(x0, y0, x1, y1, BLACK);

    layout.legend = draw_legend(c, p, frame, &dots);

    let title_scale = if text_width(p.title, 2) <= PANEL_W - 20 {
        2
    } else {
        1
    };
    let tw = text_width(p.title, title_scale);
    c.text((x0 + x1 - tw) / 2, oy + 10, p.title, title_scale, BLACK);
    let xw = text_width(p.x_label, 1);
    c.text((x0 + x1 - xw) / 2, y1 + 24, p.x_label, 1, BLACK);
    let yw = text_width(p.y_label, 1);
    c.text_up(ox + 8, (y0 + y1 + yw) / 2, p.y_label, BLACK);
    layout
}

/// Legend in the corner of the axes box that covers the fewest dots;
/// returns its box.
fn draw_legend(
    c: &mut Canvas,
    p: &Panel<'_>,
    frame: (i64, i64, i64, i64),
    dots: &[(i64, i64)],
) -> (i64, i64, i64, i64) {
    let mut entries = vec![(POINTS_LABEL, false)];
    if let Some(e) = &p.exact {
        entries.push((e.label, true));
    }
    let text_w = entries
        .iter()
        .map(|(s, _)| text_width(s, 1))
        .max()
        .unwrap_or(0);
    let (w, h) = (text_w + 40, entries.len() as i64 * 14 + 8);
    let (x0, y0, x1, y1) = frame;
    let corners = [
        (x1 - w - 6, y0 + 6),
        (x0 + 6, y0 + 6),
        (x1 - w - 6, y1 - h - 6),
        (x0 + 6, y1 - h - 6),
    ];
    let covered = |(lx, ly): (i64, i64)| {
        dots.iter()
            .filter(|(x, y)| *x >= lx && *x < lx + w && *y >= ly && *y < ly + h)
            .count()
    };
    let (lx, ly) = corners
        .into_iter()
        .min_by_key(|&k| covered(k))
        .unwrap_or(corners[0]);
    c.fill(lx, ly, lx + w, ly + h, WHITE);
    c.frame(lx, ly, lx + w, ly + h, BLACK);
    for (i, (label, is_line)) in entries.iter().enumerate() {
        let cy = ly + 8 + i as i64 * 14 + 3;
        if *is_line {
            c.fill(lx + 6, cy - 1, lx + 26, cy + 1, LINE);
        } else {
            c.fill(lx + 15, cy - 1, lx + 18, cy + 2, DOT);
        }
        c.text(lx + 32, cy - GLYPH / 2, label, 1, BLACK);
    }
    (lx - 1, ly - 1, lx + w + 1, ly + h + 1)
}

/// Draws the panels; separate from the PNG step for tests.
pub(crate) fn draw_profiles(
    panels: &[Panel<'_>],
) -> Result<(Canvas, Vec<PanelLayout>), PictureErrorKind> {
    check(panels)?;
    let mut c = Canvas::new(2 * PANEL_W as usize, 2 * PANEL_H as usize);
    let layouts = panels
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let (col, row) = (i as i64 % 2, i as i64 / 2);
            draw_panel(&mut c, p, col * PANEL_W, row * PANEL_H)
        })
        .collect();
    Ok((c, layouts))
}

/// Writes up to four panels (row by row: typically rho, v, P, u against
/// x or r) into a 1000 x 760 PNG. Each panel has a title, axis labels and
/// round-number ticks over the data range (plus 5%), particles as small
/// blue dots and the optional exact curve as a red line, with a legend
/// in the emptiest corner. NaN points are skipped.
pub fn plot_profiles(panels: &[Panel<'_>], path: &Path) -> Result<(), PictureError> {
    let (canvas, _) = draw_profiles(panels).map_err(|kind| PictureError {
        path: path.to_path_buf(),
        kind,
    })?;
    canvas.save_png(path)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::picture::tests::decode;

    fn panel<'a>(title: &'a str, x: &'a [f64], y: &'a [f64]) -> Panel<'a> {
        Panel {
            title,
            x_label: "x",
            y_label: title,
            x,
            y,
            exact: None,
        }
    }

    #[test]
    fn dots_of_y_equals_x_lie_on_the_diagonal() {
        let x: Vec<f64> = (0..200).map(|i| i as f64 / 199.0).collect();
        let (c, l) = draw_profiles(&[panel("identity", &x, &x)]).unwrap();
        let l = l[0];
        let (x0, y0, x1, y1) = l.frame;
        let (w, h) = ((x1 - x0 - 1) as f64, (y1 - y0 - 1) as f64);
        let (lx0, ly0, lx1, ly1) = l.legend;
        // The legend goes where there are no dots: top left here.
        assert!(lx1 < (x0 + x1) / 2 && ly1 < (y0 + y1) / 2, "{:?}", l.legend);
        let mut n = 0;
        for py in y0..y1 {
            for px in x0..x1 {
                let in_legend = (lx0..lx1).contains(&px) && (ly0..ly1).contains(&py);
                if c.get(px as usize, py as usize) == DOT && !in_legend {
                    n += 1;
                    let fx = (px - x0) as f64 / w;
                    let fy = (y1 - 1 - py) as f64 / h;
                    // Within a dot radius (plus rounding) of the diagonal.
                    assert!((fx - fy).abs() * w.min(h) <= 3.0, "dot at {px},{py}");
                }
            }
        }
        assert!(n > 200, "only {n} dot pixels");
        // The ends: 5% padding puts the first and last dots inside.
        let (ax, ay) = l.pixel_of(0.0, 0.0);
        let (bx, by) = l.pixel_of(1.0, 1.0);
        assert_eq!(c.get(ax.round() as usize, ay.round() as usize), DOT);
        assert_eq!(c.get(bx.round() as usize, by.round() as usize), DOT);
        assert!(ax > x0 as f64 + 10.0 && by > y0 as f64 + 10.0);
    }

    #[test]
    fn exact_curve_is_drawn_and_ticks_labelled() {
        let x: Vec<f64> = (0..50).map(|i| i as f64 / 49.0).collect();
        let y: Vec<f64> = x
            .iter()
            .map(|v| if *v < 0.5 { 1.0 } else { 0.125 })
            .collect();
        let ex = [0.0, 0.5, 0.5, 1.0];
        let ey = [1.0, 1.0, 0.125, 0.125];
        let rho = Panel {
            exact: Some(Curve {
                x: &ex,
                y: &ey,
                label: "exact",
            }),
            ..panel("density", &x, &y)
        };
        let (c, l) = draw_profiles(&[rho, panel("v", &x, &x), panel("P", &x, &y)]).unwrap();
        let l0 = l[0];
        // The vertical jump of the exact curve at x = 0.5, in red.
        let (jx, _) = l0.pixel_of(0.5, 0.5);
        let (_, mid) = l0.pixel_of(0.5, 0.6);
        assert_eq!(c.get(jx.round() as usize, mid.round() as usize), LINE);
        // Tick labels left of and below the box are drawn.
        let (x0, y0, x1, y1) = l0.frame;
        let dark = |xa: i64, ya: i64, xb: i64, yb: i64| {
            (ya..yb)
                .flat_map(|y| (xa..xb).map(move |x| (x, y)))
                .filter(|&(x, y)| c.get(x as usize, y as usize) == BLACK)
                .count()
        };
        assert!(dark(x0 - 60, y0, x0 - 8, y1) > 20);
        assert!(dark(x0, y1 + 8, x1, y1 + 16) > 20);
        // A title above the box.
        assert!(dark(x0, 5, x1, y0 - 4) > 20);
        // The unused fourth panel stays blank.
        assert!(dark(500, 380, 1000, 760) == 0);
        assert_eq!(l.len(), 3);
    }

    #[test]
    fn png_has_the_right_size() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("profiles.png");
        let x = [0.0, 1.0, f64::NAN, 2.0];
        let y = [1.0, f64::INFINITY, 3.0, 2.0];
        let c = [1.0; 4];
        let panels = [
            panel("rho", &x, &y),
            panel("v", &x, &c),
            panel("P", &[], &[]),
            panel("u", &[5.0], &[-1e-300]),
        ];
        plot_profiles(&panels, &p).unwrap();
        let (w, h, px) = decode(&p);
        assert_eq!((w, h), (1000, 760));
        assert!(px.contains(&DOT));
    }

    #[test]
    fn bad_panels_are_errors() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("x.png");
        let x = [1.0, 2.0];
        let err = |panels: &[Panel<'_>]| plot_profiles(panels, &p).unwrap_err().kind;
        assert!(matches!(err(&[]), PictureErrorKind::PanelCount(0)));
        let one = panel("a", &x, &x);
        assert!(matches!(err(&[one; 5]), PictureErrorKind::PanelCount(5)));
        assert!(matches!(
            err(&[one, panel("b", &x, &x[..1])]),
            PictureErrorKind::SeriesLength {
                panel: 1,
                x: 2,
                y: 1,
                ..
            }
        ));
        let bad_curve = Panel {
            exact: Some(Curve {
                x: &x,
                y: &[],
                label: "exact",
            }),
            ..one
        };
        assert!(matches!(
            err(&[bad_curve]),
            PictureErrorKind::SeriesLength { panel: 0, .. }
        ));
        assert!(!p.exists());
    }

    #[test]
    fn ranges_are_padded_and_never_empty() {
        assert_eq!(padded_range([0.0, 10.0].iter()), (-0.5, 10.5));
        assert_eq!(padded_range([2.0].iter()), (1.8, 2.2));
        assert_eq!(padded_range([0.0, 0.0].iter()), (-1.0, 1.0));
        assert_eq!(padded_range([f64::NAN].iter()), (0.0, 1.0));
        let (lo, hi) = padded_range([-f64::MAX, f64::MAX].iter());
        assert!(lo < hi);
    }
}
