//! Bar charts as PNG, drawn by a small rasteriser of our own: rectangles, lines and a 5×7
//! bitmap font (ASCII letters, digits and the punctuation axis labels need), scaled up. Enough
//! for a person to read counts, axes and a legend; no system fonts, no drawing library.

/// An RGB colour.
pub type Rgb = [u8; 3];

/// The background.
pub const WHITE: Rgb = [255, 255, 255];
/// Text and axes.
pub const BLACK: Rgb = [0, 0, 0];
/// Grid lines and the legend's frame.
pub const GREY: Rgb = [200, 200, 200];
/// Colours of stacked series: train, validation, test, then others.
pub const PALETTE: [Rgb; 5] = [
    [31, 119, 180],
    [255, 127, 14],
    [44, 160, 44],
    [148, 103, 189],
    [127, 127, 127],
];

/// An RGB image, row-major, 3 bytes a pixel.
#[derive(Debug, Clone, PartialEq)]
pub struct Canvas {
    /// Width \[px\].
    pub width: usize,
    /// Height \[px\].
    pub height: usize,
    /// The pixels, row by row from the top, 3 bytes (R, G, B) each.
    pub rgb: Vec<u8>,
}

/// Glyph rows, top to bottom, 5 bits each (bit 4 leftmost).
fn glyph(c: char) -> [u8; 7] {
    match c {
        ' ' => [0; 7],
        '0' => [0b01110, 0b10001, 0b10011, 0b10101, 0b11001, 0b10001, 0b01110],
        '1' => [0b00100, 0b01100, 0b00100, 0b00100, 0b00100, 0b00100, 0b01110],
        '2' => [0b01110, 0b10001, 0b00001, 0b00010, 0b00100, 0b01000, 0b11111],
        '3' => [0b11111, 0b00010, 0b00100, 0b00010, 0b00001, 0b10001, 0b01110],
        '4' => [0b00010, 0b00110, 0b01010, 0b10010, 0b11111, 0b00010, 0b00010],
        '5' => [0b11111, 0b10000, 0b11110, 0b00001, 0b00001, 0b10001, 0b01110],
        '6' => [0b00110, 0b01000, 0b10000, 0b11110, 0b10001, 0b10001, 0b01110],
        '7' => [0b11111, 0b00001, 0b00010, 0b00100, 0b01000, 0b01000, 0b01000],
        '8' => [0b01110, 0b10001, 0b10001, 0b01110, 0b10001, 0b10001, 0b01110],
        '9' => [0b01110, 0b10001, 0b10001, 0b01111, 0b00001, 0b00010, 0b01100],
        'A' => [0b01110, 0b10001, 0b10001, 0b11111, 0b10001, 0b10001, 0b10001],
        'B' => [0b11110, 0b10001, 0b10001, 0b11110, 0b10001, 0b10001, 0b11110],
        'C' => [0b01110, 0b10001, 0b10000, 0b10000, 0b10000, 0b10001, 0b01110],
        'D' => [0b11100, 0b10010, 0b10001, 0b10001, 0b10001, 0b10010, 0b11100],
        'E' => [0b11111, 0b10000, 0b10000, 0b11110, 0b10000, 0b10000, 0b11111],
        'F' => [0b11111, 0b10000, 0b10000, 0b11110, 0b10000, 0b10000, 0b10000],
        'G' => [0b01110, 0b10001, 0b10000, 0b10111, 0b10001, 0b10001, 0b01111],
        'H' => [0b10001, 0b10001, 0b10001, 0b11111, 0b10001, 0b10001, 0b10001],
        'I' => [0b01110, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b01110],
        'J' => [0b00111, 0b00010, 0b00010, 0b00010, 0b00010, 0b10010, 0b01100],
        'K' => [0b10001, 0b10010, 0b10100, 0b11000, 0b10100, 0b10010, 0b10001],
        'L' => [0b10000, 0b10000, 0b10000, 0b10000, 0b10000, 0b10000, 0b11111],
        'M' => [0b10001, 0b11011, 0b10101, 0b10101, 0b10001, 0b10001, 0b10001],
        'N' => [0b10001, 0b10001, 0b11001, 0b10101, 0b10011, 0b10001, 0b10001],
        'O' => [0b01110, 0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b01110],
        'P' => [0b11110, 0b10001, 0b10001, 0b11110, 0b10000, 0b10000, 0b10000],
        'Q' => [0b01110, 0b10001, 0b10001, 0b10001, 0b10101, 0b10010, 0b01101],
        'R' => [0b11110, 0b10001, 0b10001, 0b11110, 0b10100, 0b10010, 0b10001],
        'S' => [0b01111, 0b10000, 0b10000, 0b01110, 0b00001, 0b00001, 0b11110],
        'T' => [0b11111, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100],
        'U' => [0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b01110],
        'V' => [0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b01010, 0b00100],
        'W' => [0b10001, 0b10001, 0b10001, 0b10101, 0b10101, 0b10101, 0b01010],
        'X' => [0b10001, 0b10001, 0b01010, 0b00100, 0b01010, 0b10001, 0b10001],
        'Y' => [0b10001, 0b10001, 0b10001, 0b01010, 0b00100, 0b00100, 0b00100],
        'Z' => [0b11111, 0b00001, 0b00010, 0b00100, 0b01000, 0b10000, 0b11111],
        'a' => [0b00000, 0b00000, 0b01110, 0b00001, 0b01111, 0b10001, 0b01111],
        'b' => [0b10000, 0b10000, 0b10110, 0b11001, 0b10001, 0b10001, 0b11110],
        'c' => [0b00000, 0b00000, 0b01110, 0b10000, 0b10000, 0b10001, 0b01110],
        'd' => [0b00001, 0b00001, 0b01101, 0b10011, 0b10001, 0b10001, 0b01111],
        'e' => [0b00000, 0b00000, 0b01110, 0b10001, 0b11111, 0b10000, 0b01110],
        'f' => [0b00110, 0b01001, 0b01000, 0b11100, 0b01000, 0b01000, 0b01000],
        'h' => [0b10000, 0b10000, 0b10110, 0b11001, 0b10001, 0b10001, 0b10001],
        'i' => [0b00100, 0b00000, 0b01100, 0b00100, 0b00100, 0b00100, 0b01110],
        'k' => [0b10000, 0b10000, 0b10010, 0b10100, 0b11000, 0b10100, 0b10010],
        'l' => [0b01100, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b01110],
        'm' => [0b00000, 0b00000, 0b11010, 0b10101, 0b10101, 0b10001, 0b10001],
        'n' => [0b00000, 0b00000, 0b10110, 0b11001, 0b10001, 0b10001, 0b10001],
        'o' => [0b00000, 0b00000, 0b01110, 0b10001, 0b10001, 0b10001, 0b01110],
        'r' => [0b00000, 0b00000, 0b10110, 0b11001, 0b10000, 0b10000, 0b10000],
        's' => [0b00000, 0b00000, 0b01110, 0b10000, 0b01110, 0b00001, 0b11110],
        't' => [0b01000, 0b01000, 0b11100, 0b01000, 0b01000, 0b01001, 0b00110],
        'u' => [0b00000, 0b00000, 0b10001, 0b10001, 0b10001, 0b10011, 0b01101],
        'v' => [0b00000, 0b00000, 0b10001, 0b10001, 0b10001, 0b01010, 0b00100],
        'w' => [0b00000, 0b00000, 0b10001, 0b10001, 0b10101, 0b10101, 0b01010],
        'x' => [0b00000, 0b00000, 0b10001, 0b01010, 0b00100, 0b01010, 0b10001],
        'z' => [0b00000, 0b00000, 0b11111, 0b00010, 0b00100, 0b01000, 0b11111],
        '.' => [0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b01100, 0b01100],
        ',' => [0b00000, 0b00000, 0b00000, 0b00000, 0b01100, 0b00100, 0b01000],
        '-' => [0b00000, 0b00000, 0b00000, 0b11111, 0b00000, 0b00000, 0b00000],
        ':' => [0b00000, 0b01100, 0b01100, 0b00000, 0b01100, 0b01100, 0b00000],
        ';' => [0b00000, 0b01100, 0b01100, 0b00000, 0b01100, 0b00100, 0b01000],
        '/' => [0b00000, 0b00001, 0b00010, 0b00100, 0b01000, 0b10000, 0b00000],
        '%' => [0b11000, 0b11001, 0b00010, 0b00100, 0b01000, 0b10011, 0b00011],
        '(' => [0b00010, 0b00100, 0b01000, 0b01000, 0b01000, 0b00100, 0b00010],
        ')' => [0b01000, 0b00100, 0b00010, 0b00010, 0b00010, 0b00100, 0b01000],
        '[' => [0b01110, 0b01000, 0b01000, 0b01000, 0b01000, 0b01000, 0b01110],
        ']' => [0b01110, 0b00010, 0b00010, 0b00010, 0b00010, 0b00010, 0b01110],
        '_' => [0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b11111],
        '=' => [0b00000, 0b00000, 0b11111, 0b00000, 0b11111, 0b00000, 0b00000],
        '+' => [0b00000, 0b00100, 0b00100, 0b11111, 0b00100, 0b00100, 0b00000],
        '#' => [0b01010, 0b01010, 0b11111, 0b01010, 0b11111, 0b01010, 0b01010],
        '^' => [0b00100, 0b01010, 0b10001, 0b00000, 0b00000, 0b00000, 0b00000],
        '*' => [0b00000, 0b00100, 0b10101, 0b01110, 0b10101, 0b00100, 0b00000],
        '\'' => [0b00100, 0b00100, 0b01000, 0b00000, 0b00000, 0b00000, 0b00000],
        '|' => [0b00100; 7],
        '<' => [0b00010, 0b00100, 0b01000, 0b10000, 0b01000, 0b00100, 0b00010],
        '>' => [0b01000, 0b00100, 0b00010, 0b00001, 0b00010, 0b00100, 0b01000],
        _ => [0b01110, 0b10001, 0b00001, 0b00010, 0b00100, 0b00000, 0b00100],
    }
}

/// Glyph rows with the two descender rows below the baseline: letters that reach below it
/// have their own, the rest are [`glyph`] over two empty rows.
fn glyph9(c: char) -> [u8; 9] {
    match c {
        'g' => [
            0b00000, 0b00000, 0b01111, 0b10001, 0b10001, 0b10001, 0b01111, 0b00001, 0b01110,
        ],
        'j' => [
            0b00010, 0b00000, 0b00110, 0b00010, 0b00010, 0b00010, 0b00010, 0b10010, 0b01100,
        ],
        'p' => [
            0b00000, 0b00000, 0b11110, 0b10001, 0b10001, 0b10001, 0b11110, 0b10000, 0b10000,
        ],
        'q' => [
            0b00000, 0b00000, 0b01111, 0b10001, 0b10001, 0b10001, 0b01111, 0b00001, 0b00001,
        ],
        'y' => [
            0b00000, 0b00000, 0b10001, 0b10001, 0b10001, 0b10001, 0b01111, 0b00001, 0b01110,
        ],
        _ => {
            let g = glyph(c);
            [g[0], g[1], g[2], g[3], g[4], g[5], g[6], 0, 0]
        }
    }
}

/// Pixels of one font dot.
const SCALE: usize = 2;
/// Width of one character cell (5 dots and a space).
pub const CHAR_W: usize = 6 * SCALE;
/// Height of a capital letter (descenders reach two dots below).
pub const CHAR_H: usize = 7 * SCALE;

impl Canvas {
    /// A white canvas of `width` × `height` pixels.
    pub fn new(width: usize, height: usize) -> Self {
        Self {
            width,
            height,
            rgb: WHITE.repeat(width * height),
        }
    }

    /// The colour at (x, y) \[px\], x from the left, y from the top.
    pub fn pixel(&self, x: usize, y: usize) -> Rgb {
        let i = 3 * (y * self.width + x);
        [self.rgb[i], self.rgb[i + 1], self.rgb[i + 2]]
    }

    fn set(&mut self, x: i64, y: i64, c: Rgb) {
        if x >= 0 && y >= 0 && (x as usize) < self.width && (y as usize) < self.height {
            let i = 3 * (y as usize * self.width + x as usize);
            self.rgb[i..i + 3].copy_from_slice(&c);
        }
    }

    /// Fills [x0, x1) × [y0, y1), clipped to the canvas.
    pub fn fill(&mut self, x0: i64, y0: i64, x1: i64, y1: i64, c: Rgb) {
        for y in y0.max(0)..y1.min(self.height as i64) {
            for x in x0.max(0)..x1.min(self.width as i64) {
                self.set(x, y, c);
            }
        }
    }

    /// A horizontal line from x0 to x1 inclusive at y \[px\], clipped to the canvas.
    pub fn hline(&mut self, x0: i64, x1: i64, y: i64, c: Rgb) {
        self.fill(x0, y, x1 + 1, y + 1, c);
    }

    /// A vertical line from y0 to y1 inclusive at x \[px\], clipped to the canvas.
    pub fn vline(&mut self, x: i64, y0: i64, y1: i64, c: Rgb) {
        self.fill(x, y0, x + 1, y1 + 1, c);
    }

    /// Text with its top-left corner at (x, y).
    pub fn text(&mut self, x: i64, y: i64, s: &str, c: Rgb) {
        for (n, ch) in s.chars().enumerate() {
            let g = glyph9(ch);
            let x0 = x + (n * CHAR_W) as i64;
            for (row, bits) in g.iter().enumerate() {
                for col in 0..5 {
                    if bits >> (4 - col) & 1 == 1 {
                        let (px, py) = (x0 + (col * SCALE) as i64, y + (row * SCALE) as i64);
                        self.fill(px, py, px + SCALE as i64, py + SCALE as i64, c);
                    }
                }
            }
        }
    }

    /// Text centred on x.
    pub fn text_centred(&mut self, x: i64, y: i64, s: &str, c: Rgb) {
        self.text(x - text_width(s) as i64 / 2, y, s, c);
    }

    /// Text turned a quarter left (reading bottom to top), centred on y, left edge at x.
    pub fn text_up(&mut self, x: i64, y: i64, s: &str, c: Rgb) {
        let bottom = y + text_width(s) as i64 / 2;
        for (n, ch) in s.chars().enumerate() {
            let g = glyph9(ch);
            let y0 = bottom - (n * CHAR_W) as i64;
            for (row, bits) in g.iter().enumerate() {
                for col in 0..5 {
                    if bits >> (4 - col) & 1 == 1 {
                        let (px, py) = (x + (row * SCALE) as i64, y0 - ((col + 1) * SCALE) as i64);
                        self.fill(px, py, px + SCALE as i64, py + SCALE as i64, c);
                    }
                }
            }
        }
    }

    /// The image as PNG bytes (8-bit RGB).
    pub fn png(&self) -> Vec<u8> {
        let mut out = Vec::new();
        {
            let mut enc = png::Encoder::new(&mut out, self.width as u32, self.height as u32);
            enc.set_color(png::ColorType::Rgb);
            enc.set_depth(png::BitDepth::Eight);
            let mut w = enc.write_header().expect("writing to memory");
            w.write_image_data(&self.rgb)
                .expect("the buffer matches the size");
        }
        out
    }
}

/// Width of `s` in the chart's font \[px\].
pub fn text_width(s: &str) -> usize {
    s.chars().count() * CHAR_W
}

/// The horizontal axis of a bar chart.
#[derive(Debug, Clone, PartialEq)]
pub enum XAxis {
    /// Equal bins over [lo, hi].
    Bins {
        /// Left edge of the first bin, in the axis' unit.
        lo: f64,
        /// Right edge of the last bin, in the axis' unit.
        hi: f64,
    },
    /// One named bar per category.
    Categories(Vec<String>),
}

/// One stacked series: a count per bin or category.
#[derive(Debug, Clone, PartialEq)]
pub struct Bars {
    /// The legend's entry.
    pub name: String,
    /// Height of each bar, in bin or category order.
    pub counts: Vec<f64>,
}

/// A bar chart: stacked series over bins or categories, axes labelled, legend when stacked.
#[derive(Debug, Clone, PartialEq)]
pub struct Chart {
    /// Title above the chart.
    pub title: String,
    /// Label of the horizontal axis, with its unit.
    pub x_label: String,
    /// Label of the vertical axis.
    pub y_label: String,
    /// The horizontal axis: bins or categories.
    pub x: XAxis,
    /// The series, stacked from the bottom in palette order.
    pub series: Vec<Bars>,
}

/// About `n` round tick values (1, 2 or 5 × 10^k apart) covering [lo, hi].
pub fn ticks(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    if hi <= lo || !lo.is_finite() || !hi.is_finite() {
        return vec![lo];
    }
    let raw = (hi - lo) / n.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step + 1e-9).floor() as i64;
    (first..=last).map(|k| k as f64 * step).collect()
}

/// A tick value with as many decimals as its step needs.
pub fn tick_label(v: f64, step: f64) -> String {
    let decimals = if step >= 1.0 {
        0
    } else {
        (-step.log10()).ceil() as usize
    };
    format!("{v:.decimals$}")
}

const W: usize = 900;
const H: usize = 520;
const LEFT: i64 = 100;
const RIGHT: i64 = 30;
const TOP: i64 = 60;
const BOTTOM: i64 = 90;

impl Chart {
    /// Number of bars: the length of the first series (0 without one).
    pub fn bins(&self) -> usize {
        self.series.first().map_or(0, |s| s.counts.len())
    }

    /// Draws the chart.
    pub fn draw(&self) -> Canvas {
        let mut c = Canvas::new(W, H);
        let (x0, x1, y0, y1) = (LEFT, W as i64 - RIGHT, TOP, H as i64 - BOTTOM);
        c.text_centred(W as i64 / 2, 18, &self.title, BLACK);
        let n = self.bins().max(1);
        let totals: Vec<f64> = (0..n)
            .map(|i| {
                self.series
                    .iter()
                    .map(|s| s.counts.get(i).copied().unwrap_or(0.0))
                    .sum()
            })
            .collect();
        let top = totals.iter().copied().fold(0.0, f64::max).max(1.0);
        // Headroom above the tallest bar for the legend, up to a whole tick.
        let yt0 = ticks(0.0, top * 1.15, 6);
        let step = if yt0.len() > 1 { yt0[1] - yt0[0] } else { 1.0 };
        let y_max = (top * 1.15 / step).ceil() * step;
        let yt = ticks(0.0, y_max, 6);
        let y_of = |v: f64| y1 - ((v / y_max) * (y1 - y0) as f64).round() as i64;
        for &v in &yt {
            let y = y_of(v);
            c.hline(x0, x1, y, GREY);
            c.hline(x0 - 6, x0, y, BLACK);
            let s = tick_label(v, step);
            c.text(x0 - 10 - text_width(&s) as i64, y - CHAR_H as i64 / 2, &s, BLACK);
        }
        // Bars.
        let bw = (x1 - x0) as f64 / n as f64;
        let gap = if bw > 6.0 { 1.0 } else { 0.0 };
        for i in 0..n {
            let (bx0, bx1) = (
                x0 + (i as f64 * bw + gap).round() as i64,
                x0 + ((i + 1) as f64 * bw - gap).round() as i64,
            );
            let mut acc = 0.0;
            for (k, s) in self.series.iter().enumerate() {
                let v = s.counts.get(i).copied().unwrap_or(0.0);
                if v > 0.0 {
                    c.fill(bx0, y_of(acc + v), bx1, y_of(acc), PALETTE[k % PALETTE.len()]);
                }
                acc += v;
            }
        }
        // Axes.
        c.vline(x0, y0, y1, BLACK);
        c.hline(x0, x1, y1, BLACK);
        match &self.x {
            XAxis::Bins { lo, hi } => {
                let xt = ticks(*lo, *hi, 8);
                let step = if xt.len() > 1 { xt[1] - xt[0] } else { 1.0 };
                for v in xt {
                    let x = x0
                        + (((v - lo) / (hi - lo).max(f64::MIN_POSITIVE)) * (x1 - x0) as f64).round() as i64;
                    c.vline(x, y1, y1 + 6, BLACK);
                    c.text_centred(x, y1 + 12, &tick_label(v, step), BLACK);
                }
            }
            XAxis::Categories(names) => {
                for (i, name) in names.iter().enumerate() {
                    let x = x0 + ((i as f64 + 0.5) * bw).round() as i64;
                    c.vline(x, y1, y1 + 6, BLACK);
                    c.text_centred(x, y1 + 12, name, BLACK);
                }
            }
        }
        c.text_centred((x0 + x1) / 2, H as i64 - 34, &self.x_label, BLACK);
        c.text_up(20, (y0 + y1) / 2, &self.y_label, BLACK);
        // Legend, top right, when there is more than one series.
        if self.series.len() > 1 {
            let widest = self.series.iter().map(|s| text_width(&s.name)).max().unwrap_or(0) as i64;
            let lx = x1 - widest - 40;
            let rows = self.series.len() as i64;
            let (bx0, by0) = (lx - 8, y0 + 2);
            let (bx1, by1) = (x1 - 4, y0 + 14 + rows * (CHAR_H as i64 + 8));
            c.fill(bx0, by0, bx1, by1, WHITE);
            c.hline(bx0, bx1, by0, GREY);
            c.hline(bx0, bx1, by1, GREY);
            c.vline(bx0, by0, by1, GREY);
            c.vline(bx1, by0, by1, GREY);
            for (k, s) in self.series.iter().enumerate() {
                let ly = y0 + 8 + k as i64 * (CHAR_H as i64 + 8);
                c.fill(
                    lx,
                    ly,
                    lx + CHAR_H as i64,
                    ly + CHAR_H as i64,
                    PALETTE[k % PALETTE.len()],
                );
                c.text(lx + CHAR_H as i64 + 8, ly, &s.name, BLACK);
            }
        }
        c
    }
}

/// Counts of `values` in `bins` equal bins over [lo, hi] (hi falls in the last bin; values
/// outside and non-finite ones are not counted).
pub fn histogram(values: impl IntoIterator<Item = f64>, lo: f64, hi: f64, bins: usize) -> Vec<f64> {
    let mut out = vec![0.0; bins];
    let width = (hi - lo) / bins as f64;
    for v in values {
        if !v.is_finite() || v < lo || v > hi {
            continue;
        }
        let k = if width > 0.0 {
            (((v - lo) / width) as usize).min(bins - 1)
        } else {
            0
        };
        out[k] += 1.0;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_round_and_cover_the_range() {
        assert_eq!(ticks(0.0, 10.0, 5), [0.0, 2.0, 4.0, 6.0, 8.0, 10.0]);
        let t = ticks(0.0125, 0.09, 8);
        assert!((t[1] - t[0] - 0.01).abs() < 1e-12, "{t:?}");
        assert!(t[0] >= 0.0125 && *t.last().unwrap() <= 0.09);
        assert_eq!(tick_label(0.02, 0.01), "0.02");
        assert_eq!(tick_label(200.0, 50.0), "200");
    }

    #[test]
    fn histogram_counts_each_value_once() {
        let h = histogram([0.0, 0.5, 0.99, 1.0, 2.0, f64::NAN, -1.0], 0.0, 1.0, 2);
        assert_eq!(h, [1.0, 3.0]);
    }

    #[test]
    fn text_marks_pixels_and_every_character_used_has_a_glyph() {
        let unknown = glyph9('\u{1}');
        for ch in
            "Hs [m] Tp [s] direction (deg); sector windows count train validation test 0123456789.-:/%gjpqy"
                .chars()
                .filter(|c| *c != ' ')
        {
            assert_ne!(glyph9(ch), unknown, "{ch:?} has no glyph");
        }
        let mut c = Canvas::new(100, 30);
        c.text(2, 2, "Hs", BLACK);
        let dark = c.rgb.chunks(3).filter(|p| p == &BLACK).count();
        // 'H' has 17 dots and 's' 12, each 2×2 pixels.
        assert_eq!(dark, (17 + 12) * 4);
    }

    #[test]
    fn a_chart_draws_bars_in_proportion_and_encodes_as_png() {
        let chart = Chart {
            title: "t".into(),
            x_label: "x".into(),
            y_label: "count".into(),
            x: XAxis::Categories(vec!["a".into(), "b".into()]),
            series: vec![Bars {
                name: "all".into(),
                counts: vec![10.0, 5.0],
            }],
        };
        let c = chart.draw();
        let bar_height = |x: usize| (0..H).filter(|&y| c.pixel(x, y) == PALETTE[0]).count();
        let (xa, xb) = (LEFT as usize + (W - 130) / 4, LEFT as usize + 3 * (W - 130) / 4);
        let (ha, hb) = (bar_height(xa), bar_height(xb));
        assert!(ha > 0 && (ha as f64 / hb as f64 - 2.0).abs() < 0.02, "{ha} {hb}");
        let png = c.png();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    }
}
