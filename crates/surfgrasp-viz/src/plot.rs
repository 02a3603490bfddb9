//! Scatter plots as PNG for evaluation reports: axes with ticks and labels, points in a few
//! colours. Written here (on `imageproc` drawing and the public-domain `font8x8` glyphs)
//! because plotting crates need system fonts or a font file, and a report must render the same
//! on every machine.

use image::{Rgb, RgbImage};
use imageproc::drawing::{
    draw_cross_mut, draw_filled_circle_mut, draw_hollow_circle_mut, draw_line_segment_mut,
};

/// How a series is drawn.
#[derive(Clone, Copy, Debug)]
pub enum Marker {
    Dot,
    Circle,
    Cross,
}

/// One series of points.
pub struct Series<'a> {
    pub label: &'a str,
    pub points: &'a [(f64, f64)],
    pub colour: [u8; 3],
    pub marker: Marker,
}

/// A scatter plot.
pub struct Plot<'a> {
    pub title: &'a str,
    pub x_label: &'a str,
    pub y_label: &'a str,
    pub series: Vec<Series<'a>>,
    /// Axis ranges; `None` fits the data with a 5 % margin.
    pub x_range: Option<[f64; 2]>,
    pub y_range: Option<[f64; 2]>,
}

const W: u32 = 640;
const H: u32 = 440;
const LEFT: f32 = 70.0;
const RIGHT: f32 = 20.0;
const TOP: f32 = 34.0;
const BOTTOM: f32 = 50.0;

/// Draws `text` with 8x8 glyphs at `(x, y)` (top-left), scaled by `scale`.
pub fn draw_text(img: &mut RgbImage, x: i32, y: i32, text: &str, scale: i32, colour: [u8; 3]) {
    use font8x8::UnicodeFonts;
    for (i, ch) in text.chars().enumerate() {
        let Some(glyph) = font8x8::BASIC_FONTS.get(ch) else {
            continue;
        };
        for (row, bits) in glyph.iter().enumerate() {
            for col in 0..8 {
                if bits & (1 << col) != 0 {
                    for dy in 0..scale {
                        for dx in 0..scale {
                            let px = x + (i as i32 * 8 + col) * scale + dx;
                            let py = y + row as i32 * scale + dy;
                            if px >= 0
                                && py >= 0
                                && (px as u32) < img.width()
                                && (py as u32) < img.height()
                            {
                                img.put_pixel(px as u32, py as u32, Rgb(colour));
                            }
                        }
                    }
                }
            }
        }
    }
}

/// "Nice" tick positions covering `[a, b]`.
fn ticks(a: f64, b: f64) -> Vec<f64> {
    let span = (b - a).max(1e-12);
    let raw = span / 5.0;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| span / s <= 6.0)
        .unwrap_or(10.0 * mag);
    let mut t = (a / step).ceil() * step;
    let mut v = Vec::new();
    while t <= b + 1e-9 * span {
        v.push(t);
        t += step;
    }
    v
}

fn fmt_tick(v: f64) -> String {
    if v.abs() >= 100.0 || v == v.round() {
        format!("{v:.0}")
    } else if v.abs() >= 1.0 {
        format!("{v:.1}")
    } else {
        format!("{v:.2}")
    }
}

impl Plot<'_> {
    fn range(&self, pick: fn(&(f64, f64)) -> f64, given: Option<[f64; 2]>) -> [f64; 2] {
        if let Some(r) = given {
            return r;
        }
        let vals: Vec<f64> = self
            .series
            .iter()
            .flat_map(|s| s.points.iter().map(pick))
            .filter(|v| v.is_finite())
            .collect();
        let (lo, hi) = vals
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        if !lo.is_finite() {
            return [0.0, 1.0];
        }
        let m = ((hi - lo) * 0.05).max(1e-6);
        [lo - m, hi + m]
    }

    /// Renders the plot.
    pub fn render(&self) -> RgbImage {
        let mut img = RgbImage::from_pixel(W, H, Rgb([255, 255, 255]));
        let xr = self.range(|p| p.0, self.x_range);
        let yr = self.range(|p| p.1, self.y_range);
        let (pw, ph) = (W as f32 - LEFT - RIGHT, H as f32 - TOP - BOTTOM);
        let sx = |x: f64| LEFT + ((x - xr[0]) / (xr[1] - xr[0])) as f32 * pw;
        let sy = |y: f64| TOP + ph - ((y - yr[0]) / (yr[1] - yr[0])) as f32 * ph;
        let grey = Rgb([200, 200, 200]);
        let black = Rgb([0, 0, 0]);
        for t in ticks(xr[0], xr[1]) {
            let x = sx(t);
            draw_line_segment_mut(&mut img, (x, TOP), (x, TOP + ph), grey);
            let s = fmt_tick(t);
            draw_text(
                &mut img,
                x as i32 - 4 * s.len() as i32,
                (TOP + ph + 6.0) as i32,
                &s,
                1,
                [0, 0, 0],
            );
        }
        for t in ticks(yr[0], yr[1]) {
            let y = sy(t);
            draw_line_segment_mut(&mut img, (LEFT, y), (LEFT + pw, y), grey);
            let s = fmt_tick(t);
            draw_text(
                &mut img,
                LEFT as i32 - 6 - 8 * s.len() as i32,
                y as i32 - 4,
                &s,
                1,
                [0, 0, 0],
            );
        }
        for (a, b) in [
            ((LEFT, TOP), (LEFT + pw, TOP)),
            ((LEFT, TOP + ph), (LEFT + pw, TOP + ph)),
            ((LEFT, TOP), (LEFT, TOP + ph)),
            ((LEFT + pw, TOP), (LEFT + pw, TOP + ph)),
        ] {
            draw_line_segment_mut(&mut img, a, b, black);
        }
        draw_text(&mut img, LEFT as i32, 8, self.title, 2, [0, 0, 0]);
        draw_text(
            &mut img,
            (LEFT + pw / 2.0) as i32 - 4 * self.x_label.len() as i32,
            H as i32 - 18,
            self.x_label,
            1,
            [0, 0, 0],
        );
        draw_text(&mut img, 4, TOP as i32 - 14, self.y_label, 1, [0, 0, 0]);
        for (k, s) in self.series.iter().enumerate() {
            let c = Rgb(s.colour);
            for &(x, y) in s.points {
                if !(x.is_finite() && y.is_finite()) {
                    continue;
                }
                let (px, py) = (
                    sx(x.clamp(xr[0], xr[1])) as i32,
                    sy(y.clamp(yr[0], yr[1])) as i32,
                );
                match s.marker {
                    Marker::Dot => draw_filled_circle_mut(&mut img, (px, py), 2, c),
                    Marker::Circle => draw_hollow_circle_mut(&mut img, (px, py), 4, c),
                    Marker::Cross => draw_cross_mut(&mut img, c, px, py),
                }
            }
            // Legend, top right.
            let ly = TOP as i32 + 8 + 14 * k as i32;
            let lx = (LEFT + pw) as i32 - 10 - 8 * s.label.len() as i32;
            draw_filled_circle_mut(&mut img, (lx - 10, ly + 3), 3, c);
            draw_text(&mut img, lx, ly, s.label, 1, s.colour);
        }
        img
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_round_and_cover_the_range() {
        assert_eq!(ticks(0.0, 10.0), vec![0.0, 2.0, 4.0, 6.0, 8.0, 10.0]);
        let t = ticks(0.23, 0.97);
        assert!(t.len() >= 3 && t[0] >= 0.23 && *t.last().unwrap() <= 0.97);
    }

    #[test]
    fn points_land_where_the_axes_say() {
        let pts = [(0.0, 0.0), (10.0, 10.0)];
        let p = Plot {
            title: "t",
            x_label: "x",
            y_label: "y",
            series: vec![Series {
                label: "s",
                points: &pts,
                colour: [255, 0, 0],
                marker: Marker::Dot,
            }],
            x_range: Some([0.0, 10.0]),
            y_range: Some([0.0, 10.0]),
        };
        let img = p.render();
        // (0, 0) is the plot's bottom-left corner.
        assert_eq!(
            img.get_pixel(LEFT as u32, (H as f32 - BOTTOM) as u32 - 1).0,
            [255, 0, 0]
        );
    }
}
