//! The font every figure's text is laid out and drawn with: DejaVu Sans,
//! embedded in the binary (`assets/fonts/`, with its licence), registered
//! with plotters as "sans-serif" the first time a figure is drawn. With
//! plotters' `ab_glyph` text the SVG figures size their labels from the
//! same font the PNG figures rasterise, and neither needs a font on the
//! system. This module owns that registration; it reads no files (the
//! font is compiled in).

use plotters::style::{FontStyle, register_font};
use std::sync::OnceLock;

/// DejaVu Sans 2.37 from Debian's fonts-dejavu-core, unmodified.
static DEJAVU_SANS: &[u8] = include_bytes!("../assets/fonts/DejaVuSans.ttf");

/// The embedded font did not parse: a defect of the build, said once.
#[derive(Debug, Clone, Copy, thiserror::Error)]
#[error("the embedded font DejaVuSans.ttf ({bytes} bytes) is not a font plotters can read")]
pub struct FontError {
    bytes: usize,
}

/// Register the embedded font (once; later calls return the first
/// outcome). Every drawing of a figure calls this first, since plotters
/// fails on text in a font family it has not been given.
pub fn register() -> Result<(), FontError> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED
        .get_or_init(|| register_font("sans-serif", FontStyle::Normal, DEJAVU_SANS).is_ok());
    if ok {
        Ok(())
    } else {
        Err(FontError {
            bytes: DEJAVU_SANS.len(),
        })
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_embedded_font_registers() {
        super::register().unwrap();
        super::register().unwrap();
    }
}
