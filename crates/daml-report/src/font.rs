//! The bundled font, registered with plotters' ab_glyph text renderer once per process.

use std::sync::OnceLock;

use plotters::style::{register_font, FontStyle};

/// DejaVu Sans (Bitstream Vera / DejaVu licence, see `assets/LICENSE-DejaVu.txt`).
static DEJAVU_SANS: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// The family name text is drawn with; plotters' `FontFamily::SansSerif` maps to it.
pub(crate) const FAMILY: &str = "sans-serif";

/// Registers the bundled font as [`FAMILY`] (all styles fall back to it). Idempotent and
/// thread-safe; an error (the bundled file does not parse) is remembered.
pub(crate) fn ensure_registered() -> Result<(), String> {
    static REGISTERED: OnceLock<Result<(), String>> = OnceLock::new();
    REGISTERED
        .get_or_init(|| {
            register_font(FAMILY, FontStyle::Normal, DEJAVU_SANS)
                .map_err(|_| "the bundled DejaVu Sans font cannot be parsed".to_string())
        })
        .clone()
}

#[cfg(test)]
mod tests {
    #[test]
    fn bundled_font_registers() {
        super::ensure_registered().unwrap();
        super::ensure_registered().unwrap();
    }
}
