//! PNG: the SVG of a picture rasterised in Rust (resvg), with DejaVu Sans compiled into the
//! binary (assets/fonts, Bitstream Vera licence) so text looks the same on every machine and
//! no system font, browser or Python is needed. Same SVG, same PNG bytes.

use std::sync::{Arc, OnceLock};

use resvg::{tiny_skia, usvg};

use crate::error::{Error, Result};

static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

fn options() -> &'static usvg::Options<'static> {
    static OPTIONS: OnceLock<usvg::Options<'static>> = OnceLock::new();
    OPTIONS.get_or_init(|| {
        let mut db = usvg::fontdb::Database::new();
        db.load_font_data(FONT.to_vec());
        db.set_sans_serif_family("DejaVu Sans");
        usvg::Options { font_family: "DejaVu Sans".into(), fontdb: Arc::new(db), ..usvg::Options::default() }
    })
}

/// Rasterises an SVG at its own size (1 px per SVG unit). The error says what failed; the
/// caller names the file.
pub fn svg_to_png(svg: &str) -> Result<Vec<u8>> {
    let tree = usvg::Tree::from_str(svg, options()).map_err(|e| Error::Picture(format!("the picture's SVG does not parse ({e})")))?;
    let size = tree.size().to_int_size();
    let mut pixmap = tiny_skia::Pixmap::new(size.width(), size.height())
        .ok_or_else(|| Error::Picture(format!("a {}×{} picture is too large to rasterise", size.width(), size.height())))?;
    resvg::render(&tree, tiny_skia::Transform::identity(), &mut pixmap.as_mut());
    pixmap.encode_png().map_err(|e| Error::Picture(format!("PNG encoding failed ({e})")))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Decodes the PNG back with tiny-skia: (width, height, RGBA of pixel (x, y)).
    fn pixel(png: &[u8], x: u32, y: u32) -> (u32, u32, [u8; 4]) {
        let p = tiny_skia::Pixmap::decode_png(png).expect("a PNG");
        let c = p.pixel(x, y).expect("inside").demultiply();
        (p.width(), p.height(), [c.red(), c.green(), c.blue(), c.alpha()])
    }

    #[test]
    fn a_red_square_and_text_rasterise_deterministically() {
        let svg = "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"40\" height=\"30\"><rect width=\"40\" height=\"30\" fill=\"white\"/>\
                   <rect x=\"10\" y=\"10\" width=\"10\" height=\"10\" fill=\"#ff0000\"/><text x=\"22\" y=\"20\" font-size=\"10\">Ag</text></svg>";
        let png = svg_to_png(svg).unwrap();
        assert_eq!(pixel(&png, 15, 15), (40, 30, [255, 0, 0, 255]));
        assert_eq!(pixel(&png, 2, 2).2, [255, 255, 255, 255]);
        // The bundled font drew the text: some dark pixels right of the square.
        let p = tiny_skia::Pixmap::decode_png(&png).unwrap();
        let dark = (22..40).flat_map(|x| (10..21).map(move |y| (x, y))).filter(|&(x, y)| p.pixel(x, y).unwrap().red() < 128).count();
        assert!(dark > 10, "text pixels: {dark}");
        assert_eq!(png, svg_to_png(svg).unwrap(), "same SVG, same bytes");
    }

    #[test]
    fn bad_svg_is_an_error() {
        assert!(svg_to_png("<svg").is_err());
    }
}
