//! A tiny indexed-colour canvas: filled rectangles, thick lines and discs, enough for
//! stick figures.

/// Palette indices (see [`PALETTE`]).
pub mod ink {
    /// Background.
    pub const PAPER: u8 = 0;
    /// Floor line and panel frames.
    pub const FLOOR: u8 = 1;
    /// Central bones (spine, neck, head).
    pub const CENTRE: u8 = 2;
    /// The body's left side.
    pub const LEFT: u8 = 3;
    /// The body's right side.
    pub const RIGHT: u8 = 4;
    /// Beat flash.
    pub const BEAT: u8 = 5;
    /// Beat indicator between beats.
    pub const IDLE: u8 = 6;
    /// Progress bar.
    pub const PROGRESS: u8 = 7;
}

/// RGB triples of the palette, indexed by the [`ink`] constants.
pub const PALETTE: [u8; 24] = [
    250, 250, 247, // paper
    200, 200, 196, // floor
    40, 40, 48, // centre
    40, 110, 220, // left
    215, 50, 50, // right
    255, 150, 0, // beat
    225, 225, 220, // idle
    120, 170, 120, // progress
];

/// A `width × height` image of palette indices.
#[derive(Debug, Clone)]
pub struct Canvas {
    /// Width, pixels.
    pub width: usize,
    /// Height, pixels.
    pub height: usize,
    /// Row-major palette indices.
    pub pixels: Vec<u8>,
}

impl Canvas {
    /// A blank canvas.
    pub fn new(width: usize, height: usize) -> Self {
        Self {
            width,
            height,
            pixels: vec![ink::PAPER; width * height],
        }
    }

    /// Paints everything with the background.
    pub fn clear(&mut self) {
        self.pixels.fill(ink::PAPER);
    }

    /// Sets one pixel (outside the canvas is ignored).
    pub fn dot(&mut self, x: i64, y: i64, c: u8) {
        if x >= 0 && y >= 0 && (x as usize) < self.width && (y as usize) < self.height {
            self.pixels[y as usize * self.width + x as usize] = c;
        }
    }

    /// Fills the rectangle `[x0, x1) × [y0, y1)` (clipped).
    pub fn rect(&mut self, x0: i64, y0: i64, x1: i64, y1: i64, c: u8) {
        for y in y0.max(0)..y1.min(self.height as i64) {
            for x in x0.max(0)..x1.min(self.width as i64) {
                self.pixels[y as usize * self.width + x as usize] = c;
            }
        }
    }

    /// A filled disc of radius `r` around `(cx, cy)`.
    pub fn disc(&mut self, cx: f32, cy: f32, r: f32, c: u8) {
        let ri = r.ceil() as i64;
        let (x0, y0) = (cx.round() as i64, cy.round() as i64);
        for dy in -ri..=ri {
            for dx in -ri..=ri {
                if (dx * dx + dy * dy) as f32 <= r * r {
                    self.dot(x0 + dx, y0 + dy, c);
                }
            }
        }
    }

    /// A line `thick` pixels wide from `a` to `b` (non-finite ends draw nothing).
    pub fn line(&mut self, a: (f32, f32), b: (f32, f32), thick: f32, c: u8) {
        if !(a.0.is_finite() && a.1.is_finite() && b.0.is_finite() && b.1.is_finite()) {
            return;
        }
        let len = ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt();
        // Long lines (a figure thrown far off) are cut to the canvas diagonal's worth.
        let steps = (len.min(4.0 * (self.width + self.height) as f32)).ceil() as usize + 1;
        let r = 0.5 * thick;
        for k in 0..=steps {
            let t = k as f32 / steps as f32;
            let (x, y) = (a.0 + (b.0 - a.0) * t, a.1 + (b.1 - a.1) * t);
            if r <= 0.5 {
                self.dot(x.round() as i64, y.round() as i64, c);
            } else {
                self.disc(x, y, r, c);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn drawing_is_clipped_and_lines_reach_both_ends() {
        let mut c = Canvas::new(10, 8);
        c.line((1.0, 1.0), (8.0, 6.0), 1.0, ink::LEFT);
        assert_eq!(c.pixels[10 + 1], ink::LEFT);
        assert_eq!(c.pixels[6 * 10 + 8], ink::LEFT);
        c.line((-100.0, 3.0), (100.0, 3.0), 3.0, ink::RIGHT);
        c.line((f32::NAN, 0.0), (1.0, 1.0), 3.0, ink::BEAT);
        assert!(c.pixels.iter().all(|&p| p != ink::BEAT));
        c.rect(-5, -5, 3, 2, ink::FLOOR);
        assert_eq!(c.pixels[0], ink::FLOOR);
        assert_eq!(c.pixels.len(), 80);
    }
}
