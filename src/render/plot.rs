//! A scatter plot with a log-scaled x axis, drawn with the bitmap font of [`super::legend`]:
//! enough for `lavascape tradeoff`'s wall time against error, with no plotting dependency.

use image::{Rgb, RgbImage};

use crate::render::legend::{draw_text, text_width};

/// One series: a name for the key, a colour, and its (x, y) points with a label each
/// (empty for none).
pub struct Series {
    pub name: String,
    pub colour: [u8; 3],
    /// Rings instead of filled squares: a second series of the same colour.
    pub hollow: bool,
    pub points: Vec<(f64, f64, String)>,
}

/// What the axes say.
pub struct Axes {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    /// y range (the x range is the data's, in decades).
    pub y_range: (f64, f64),
}

const W: u32 = 960;
const H: u32 = 600;
const LEFT: u32 = 90;
const RIGHT: u32 = 220;
const TOP: u32 = 50;
const BOTTOM: u32 = 70;
const INK: [u8; 3] = [30, 30, 30];
const GRID: [u8; 3] = [225, 225, 225];
const PAPER: [u8; 3] = [255, 255, 255];

fn rect(img: &mut RgbImage, x0: i64, y0: i64, x1: i64, y1: i64, colour: [u8; 3]) {
    for y in y0.max(0)..=y1.min(img.height() as i64 - 1) {
        for x in x0.max(0)..=x1.min(img.width() as i64 - 1) {
            img.put_pixel(x as u32, y as u32, Rgb(colour));
        }
    }
}

/// Draws the plot: x on a log10 axis over the decades the data spans, y linear.
pub fn scatter_log_x(series: &[Series], axes: &Axes) -> RgbImage {
    let mut img = RgbImage::from_pixel(W, H, Rgb(PAPER));
    let xs = series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.0))
        .filter(|x| x.is_finite() && *x > 0.0);
    let (lo, hi) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
        (a.min(x), b.max(x))
    });
    let (d0, d1) = if lo.is_finite() {
        let (a, b) = (lo.log10().floor(), hi.log10().ceil());
        (a, if b > a { b } else { a + 1.0 })
    } else {
        (0.0, 1.0)
    };
    let (y0, y1) = axes.y_range;
    let (pw, ph) = ((W - LEFT - RIGHT) as f64, (H - TOP - BOTTOM) as f64);
    let px = |x: f64| LEFT as f64 + (x.log10() - d0) / (d1 - d0) * pw;
    let py = |y: f64| TOP as f64 + (1.0 - (y - y0) / (y1 - y0)) * ph;
    // Grid and ticks: every decade (and 2x, 5x) on x, tenths on y.
    let mut d = d0;
    while d <= d1 + 1e-9 {
        for m in [1.0, 2.0, 5.0] {
            let x = m * 10f64.powf(d);
            if x.log10() > d1 + 1e-9 {
                break;
            }
            let gx = px(x) as i64;
            rect(&mut img, gx, TOP as i64, gx, (H - BOTTOM) as i64, GRID);
            let label = if x >= 1.0 {
                format!("{x:.0}")
            } else {
                format!("{x}")
            };
            let tw = text_width(&label, 2) as i64;
            draw_text(
                &mut img,
                (gx - tw / 2).max(0) as u32,
                H - BOTTOM + 8,
                &label,
                2,
                INK,
            );
        }
        d += 1.0;
    }
    for k in 0..=10 {
        let y = y0 + (y1 - y0) * k as f64 / 10.0;
        let gy = py(y) as i64;
        rect(&mut img, LEFT as i64, gy, (W - RIGHT) as i64, gy, GRID);
        if k % 2 == 0 {
            let label = format!("{y:.1}");
            let tw = text_width(&label, 2);
            draw_text(
                &mut img,
                LEFT - tw - 8,
                (gy - 5).max(0) as u32,
                &label,
                2,
                INK,
            );
        }
    }
    // Frame.
    let (l, r, t, b) = (
        LEFT as i64,
        (W - RIGHT) as i64,
        TOP as i64,
        (H - BOTTOM) as i64,
    );
    rect(&mut img, l, t, r, t + 1, INK);
    rect(&mut img, l, b - 1, r, b, INK);
    rect(&mut img, l, t, l + 1, b, INK);
    rect(&mut img, r - 1, t, r, b, INK);
    // Points: 9 x 9 squares (rings with a 5 x 5 white middle where hollow).
    for s in series {
        for (x, y, label) in &s.points {
            let (x, y) = (*x, *y);
            if !(x.is_finite() && x > 0.0 && y.is_finite()) {
                continue;
            }
            let (cx, cy) = (px(x) as i64, py(y.clamp(y0, y1)) as i64);
            rect(&mut img, cx - 5, cy - 5, cx + 5, cy + 5, INK);
            rect(&mut img, cx - 4, cy - 4, cx + 4, cy + 4, s.colour);
            if s.hollow {
                rect(&mut img, cx - 2, cy - 2, cx + 2, cy + 2, PAPER);
            }
            if !label.is_empty() {
                draw_text(
                    &mut img,
                    (cx + 8) as u32,
                    (cy - 2).max(0) as u32,
                    label,
                    1,
                    INK,
                );
            }
        }
    }
    // Labels and key.
    let tw = text_width(&axes.title, 3);
    draw_text(&mut img, (W - tw) / 2, 14, &axes.title, 3, INK);
    let xw = text_width(&axes.x_label, 2);
    draw_text(
        &mut img,
        LEFT + (W - LEFT - RIGHT - xw) / 2,
        H - 30,
        &axes.x_label,
        2,
        INK,
    );
    draw_text(&mut img, 8, TOP - 22, &axes.y_label, 2, INK);
    for (k, s) in series.iter().enumerate() {
        let y = TOP as i64 + 10 + 26 * k as i64;
        let x = (W - RIGHT + 20) as i64;
        rect(&mut img, x, y, x + 10, y + 10, INK);
        rect(&mut img, x + 1, y + 1, x + 9, y + 9, s.colour);
        if s.hollow {
            rect(&mut img, x + 3, y + 3, x + 7, y + 7, PAPER);
        }
        draw_text(&mut img, x as u32 + 18, y as u32, &s.name, 2, INK);
    }
    img
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn points_land_where_their_values_say() {
        let s = vec![
            Series {
                name: "a".into(),
                colour: [200, 0, 0],
                hollow: false,
                points: vec![(10.0, 1.0, String::new()), (100.0, 0.0, "B".into())],
            },
            Series {
                name: "b".into(),
                colour: [0, 0, 200],
                hollow: true,
                points: vec![(10f64.powf(1.5), 0.5, String::new())],
            },
        ];
        let img = scatter_log_x(
            &s,
            &Axes {
                title: "T".into(),
                x_label: "X".into(),
                y_label: "Y".into(),
                y_range: (0.0, 1.0),
            },
        );
        // x spans one decade [10, 100]: the first point at the left edge, top; the second
        // at the right edge, bottom.
        let red = Rgb([200, 0, 0]);
        assert_eq!(*img.get_pixel(LEFT + 2, TOP + 2), red);
        assert_eq!(*img.get_pixel(W - RIGHT - 3, H - BOTTOM - 3), red);
        // The middle of the plot holds no point.
        let mid = img.get_pixel((LEFT + W - RIGHT) / 2, (TOP + H - BOTTOM) / 2);
        assert_ne!(*mid, red);
        // The hollow point, half a decade and half the range in: a blue ring, white inside.
        let (cx, cy) = ((LEFT + W - RIGHT) / 2, (TOP + H - BOTTOM) / 2);
        let blue = Rgb([0, 0, 200]);
        assert_eq!(*img.get_pixel(cx, cy), Rgb(PAPER));
        assert!(
            [cx - 4, cx + 3]
                .iter()
                .any(|&x| *img.get_pixel(x, cy) == blue)
        );
    }
}
