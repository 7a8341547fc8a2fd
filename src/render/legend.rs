//! Colour ramps and a colour bar with numeric labels (a 3 x 5 bitmap font for digits, capital
//! letters, 'm' and a little punctuation; other lower-case letters are drawn as capitals), so
//! maps and plots are readable without a font library.

use image::{Rgb, RgbImage};

/// A perceptually ordered ramp (dark purple - blue - green - yellow, viridis-like), t in [0, 1].
pub fn ramp(t: f32) -> [u8; 3] {
    const STOPS: [[f32; 3]; 5] = [
        [68.0, 1.0, 84.0],
        [59.0, 82.0, 139.0],
        [33.0, 145.0, 140.0],
        [94.0, 201.0, 98.0],
        [253.0, 231.0, 37.0],
    ];
    let t = t.clamp(0.0, 1.0) * 4.0;
    let i = (t.floor() as usize).min(3);
    let f = t - i as f32;
    [0, 1, 2].map(|k| (STOPS[i][k] + (STOPS[i + 1][k] - STOPS[i][k]) * f) as u8)
}

const GLYPHS: &[(char, [u8; 5])] = &[
    ('0', [0b111, 0b101, 0b101, 0b101, 0b111]),
    ('1', [0b010, 0b110, 0b010, 0b010, 0b111]),
    ('2', [0b111, 0b001, 0b111, 0b100, 0b111]),
    ('3', [0b111, 0b001, 0b111, 0b001, 0b111]),
    ('4', [0b101, 0b101, 0b111, 0b001, 0b001]),
    ('5', [0b111, 0b100, 0b111, 0b001, 0b111]),
    ('6', [0b111, 0b100, 0b111, 0b101, 0b111]),
    ('7', [0b111, 0b001, 0b010, 0b010, 0b010]),
    ('8', [0b111, 0b101, 0b111, 0b101, 0b111]),
    ('9', [0b111, 0b101, 0b111, 0b001, 0b111]),
    ('.', [0b000, 0b000, 0b000, 0b000, 0b010]),
    ('-', [0b000, 0b000, 0b111, 0b000, 0b000]),
    ('m', [0b000, 0b000, 0b111, 0b111, 0b101]),
    ('A', [0b010, 0b101, 0b111, 0b101, 0b101]),
    ('B', [0b110, 0b101, 0b110, 0b101, 0b110]),
    ('C', [0b011, 0b100, 0b100, 0b100, 0b011]),
    ('D', [0b110, 0b101, 0b101, 0b101, 0b110]),
    ('E', [0b111, 0b100, 0b110, 0b100, 0b111]),
    ('F', [0b111, 0b100, 0b110, 0b100, 0b100]),
    ('G', [0b011, 0b100, 0b101, 0b101, 0b011]),
    ('H', [0b101, 0b101, 0b111, 0b101, 0b101]),
    ('I', [0b111, 0b010, 0b010, 0b010, 0b111]),
    ('J', [0b001, 0b001, 0b001, 0b101, 0b010]),
    ('K', [0b101, 0b101, 0b110, 0b101, 0b101]),
    ('L', [0b100, 0b100, 0b100, 0b100, 0b111]),
    ('M', [0b101, 0b111, 0b111, 0b101, 0b101]),
    ('N', [0b110, 0b101, 0b101, 0b101, 0b101]),
    ('O', [0b010, 0b101, 0b101, 0b101, 0b010]),
    ('P', [0b110, 0b101, 0b110, 0b100, 0b100]),
    ('Q', [0b010, 0b101, 0b101, 0b110, 0b011]),
    ('R', [0b110, 0b101, 0b110, 0b101, 0b101]),
    ('S', [0b011, 0b100, 0b010, 0b001, 0b110]),
    ('T', [0b111, 0b010, 0b010, 0b010, 0b010]),
    ('U', [0b101, 0b101, 0b101, 0b101, 0b111]),
    ('V', [0b101, 0b101, 0b101, 0b101, 0b010]),
    ('W', [0b101, 0b101, 0b111, 0b111, 0b101]),
    ('X', [0b101, 0b101, 0b010, 0b101, 0b101]),
    ('Y', [0b101, 0b101, 0b010, 0b010, 0b010]),
    ('Z', [0b111, 0b001, 0b010, 0b100, 0b111]),
    ('=', [0b000, 0b111, 0b000, 0b111, 0b000]),
    ('/', [0b001, 0b001, 0b010, 0b100, 0b100]),
    (',', [0b000, 0b000, 0b000, 0b010, 0b100]),
    (':', [0b000, 0b010, 0b000, 0b010, 0b000]),
    ('(', [0b010, 0b100, 0b100, 0b100, 0b010]),
    (')', [0b010, 0b001, 0b001, 0b001, 0b010]),
    ('%', [0b101, 0b001, 0b010, 0b100, 0b101]),
    (' ', [0, 0, 0, 0, 0]),
];

fn glyph(ch: char) -> Option<&'static [u8; 5]> {
    let find = |c: char| GLYPHS.iter().find(|(g, _)| *g == c).map(|(_, rows)| rows);
    find(ch).or_else(|| find(ch.to_ascii_uppercase()))
}

/// Width in pixels of `text` drawn at `scale`.
pub fn text_width(text: &str, scale: u32) -> u32 {
    text.chars().count() as u32 * 4 * scale
}

/// Draws `text` with its top-left corner at (x, y), each font pixel `scale` x `scale`.
pub fn draw_text(img: &mut RgbImage, x: u32, y: u32, text: &str, scale: u32, colour: [u8; 3]) {
    let mut cx = x;
    for ch in text.chars() {
        let Some(rows) = glyph(ch) else {
            cx += 4 * scale;
            continue;
        };
        for (ry, bits) in rows.iter().enumerate() {
            for rx in 0..3 {
                if bits & (0b100 >> rx) != 0 {
                    for dy in 0..scale {
                        for dx in 0..scale {
                            let (px, py) = (cx + rx * scale + dx, y + ry as u32 * scale + dy);
                            if px < img.width() && py < img.height() {
                                img.put_pixel(px, py, Rgb(colour));
                            }
                        }
                    }
                }
            }
        }
        cx += 4 * scale;
    }
}

/// Adds a vertical colour bar to the right of `map`, labelled `lo` at the bottom and `hi` at
/// the top (with `unit`), and returns the wider image.
pub fn with_colour_bar(
    map: &RgbImage,
    lo: f64,
    hi: f64,
    unit: &str,
    colour: impl Fn(f32) -> [u8; 3],
) -> RgbImage {
    let (w, h) = map.dimensions();
    let scale = (h / 160).clamp(1, 4);
    let bar_w = 12 * scale;
    let label_w = 4 * scale * 9;
    let mut out = RgbImage::from_pixel(w + bar_w + label_w + 6 * scale, h, Rgb([255, 255, 255]));
    image::imageops::replace(&mut out, map, 0, 0);
    let (top, bottom) = (4 * scale, h.saturating_sub(4 * scale));
    let x0 = w + 3 * scale;
    for y in top..bottom {
        let t = 1.0 - (y - top) as f32 / (bottom - top).max(1) as f32;
        for x in x0..x0 + bar_w {
            out.put_pixel(x, y, Rgb(colour(t)));
        }
    }
    let fmt = |v: f64| {
        if v.abs() >= 100.0 || v == 0.0 {
            format!("{v:.0}{unit}")
        } else {
            format!("{v:.2}{unit}")
        }
    };
    let lx = x0 + bar_w + 2 * scale;
    draw_text(&mut out, lx, top, &fmt(hi), scale, [0, 0, 0]);
    draw_text(
        &mut out,
        lx,
        bottom.saturating_sub(5 * scale),
        &fmt(lo),
        scale,
        [0, 0, 0],
    );
    draw_text(
        &mut out,
        lx,
        (top + bottom) / 2,
        &fmt((lo + hi) / 2.0),
        scale,
        [0, 0, 0],
    );
    out
}

/// Adds a key to the right of `map`: per entry a swatch of its colour and its label, top
/// down, and returns the wider image.
pub fn with_key(map: &RgbImage, entries: &[([u8; 3], String)]) -> RgbImage {
    let (w, h) = map.dimensions();
    let scale = (h / 160).clamp(1, 4);
    let swatch = 8 * scale;
    let row = swatch + 4 * scale;
    let label_w = entries
        .iter()
        .map(|(_, label)| text_width(label, scale))
        .max()
        .unwrap_or(0);
    let key_w = 3 * scale + swatch + 3 * scale + label_w + 3 * scale;
    let key_h = 4 * scale + row * entries.len() as u32;
    let mut out = RgbImage::from_pixel(w + key_w, h.max(key_h), Rgb([255, 255, 255]));
    image::imageops::replace(&mut out, map, 0, 0);
    let x0 = w + 3 * scale;
    for (k, (colour, label)) in entries.iter().enumerate() {
        let y0 = 4 * scale + k as u32 * row;
        for y in y0..y0 + swatch {
            for x in x0..x0 + swatch {
                out.put_pixel(x, y, Rgb(*colour));
            }
        }
        let text_y = y0 + (swatch - 5 * scale) / 2;
        draw_text(
            &mut out,
            x0 + swatch + 3 * scale,
            text_y,
            label,
            scale,
            [0, 0, 0],
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ramp_ends_and_text_pixels() {
        assert_eq!(ramp(0.0), [68, 1, 84]);
        assert_eq!(ramp(1.0), [253, 231, 37]);
        let mut img = RgbImage::new(20, 10);
        draw_text(&mut img, 0, 0, "1", 1, [255, 0, 0]);
        // '1' is 010 / 110 / 010 / 010 / 111.
        assert_eq!(img.get_pixel(1, 0).0, [255, 0, 0]);
        assert_eq!(img.get_pixel(0, 0).0, [0, 0, 0]);
        assert_eq!(img.get_pixel(0, 4).0, [255, 0, 0]);
        let bar = with_colour_bar(&RgbImage::new(100, 200), 0.0, 5.0, "m", ramp);
        assert!(bar.width() > 100);
        let (got, want) = (bar.get_pixel(105, 195).0, ramp(0.0));
        assert!(
            (0..3).all(|k| (got[k] as i32 - want[k] as i32).abs() <= 2),
            "bottom of the bar is lo: {got:?}"
        );
    }

    #[test]
    fn a_key_draws_each_swatch_beside_the_map() {
        let map = RgbImage::from_pixel(160, 160, Rgb([9, 9, 9]));
        let entries = [
            ([200, 0, 0], "A".to_string()),
            ([0, 0, 200], "BB".to_string()),
        ];
        let keyed = with_key(&map, &entries);
        // Scale 1: 3 + 8 swatch + 3 + 8 ("BB") + 3 pixels to the right of the map.
        assert_eq!(keyed.dimensions(), (160 + 25, 160));
        assert_eq!(keyed.get_pixel(10, 10).0, [9, 9, 9], "the map is kept");
        // Swatch k spans rows 4 + 12 k .. 12 + 12 k, columns 163..171.
        assert_eq!(keyed.get_pixel(165, 6).0, [200, 0, 0]);
        assert_eq!(keyed.get_pixel(165, 18).0, [0, 0, 200]);
        assert_eq!(
            keyed.get_pixel(165, 14).0,
            [255, 255, 255],
            "a gap between rows"
        );
        // Some of the label's pixels are black, right of the swatch.
        let inked = (174..185).any(|x| (4..12).any(|y| keyed.get_pixel(x, y).0 == [0, 0, 0]));
        assert!(inked);
        // A key taller than the map makes the image taller.
        let many: Vec<_> = (0..20).map(|k| ([k as u8, 0, 0], format!("{k}"))).collect();
        assert_eq!(with_key(&map, &many).height(), 4 + 12 * 20);
    }
}
