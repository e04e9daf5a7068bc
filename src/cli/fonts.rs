//! The font every figure is drawn with, built into the binary so that the
//! PNG and SVG figures look the same on any machine (DejaVu Sans; its
//! licence is beside it in `assets/fonts/`).

use std::sync::Once;

use plotters::style::FontStyle;

static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

/// Registers the font as `sans-serif` (once).
pub fn register() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        for style in [
            FontStyle::Normal,
            FontStyle::Bold,
            FontStyle::Italic,
            FontStyle::Oblique,
        ] {
            plotters::style::register_font("sans-serif", style, FONT)
                .unwrap_or_else(|_| panic!("the built-in font is a valid TrueType font"));
        }
    });
}
