//! One style for every figure: the shipped font, a colour-blind-safe palette, labels.

use std::sync::Once;

use plotters::style::{FontStyle, RGBColor, register_font};

/// The font family every text uses: DejaVu Sans, shipped in `assets/fonts/` (Bitstream
/// Vera licence) and registered from its bytes, so no system font is needed.
pub const FONT: &str = "DejaVu Sans";

static REGULAR: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
static BOLD: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans-Bold.ttf");

/// Registers the shipped font with plotters (once per process).
pub fn register_fonts() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The bytes are a valid TrueType file checked in with the repository.
        let _ = register_font(FONT, FontStyle::Normal, REGULAR);
        let _ = register_font(FONT, FontStyle::Bold, BOLD);
    });
}

/// Okabe & Ito's colour-blind-safe palette (yellow last: it is light on white).
pub const PALETTE: [RGBColor; 8] = [
    RGBColor(0, 114, 178),   // blue
    RGBColor(213, 94, 0),    // vermillion
    RGBColor(0, 158, 115),   // bluish green
    RGBColor(204, 121, 167), // reddish purple
    RGBColor(230, 159, 0),   // orange
    RGBColor(86, 180, 233),  // sky blue
    RGBColor(0, 0, 0),       // black
    RGBColor(240, 228, 66),  // yellow
];

/// Grey for context curves.
pub const GREY: RGBColor = RGBColor(170, 170, 170);

/// Colour of the i-th series.
pub fn colour(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// Title font size (px) at the default figure sizes.
pub const TITLE: u32 = 22;
/// Axis-description font size.
pub const LABEL: u32 = 17;
/// Tick-label font size.
pub const TICK: u32 = 14;
