//! PNG frames decoded as OpenCV's `imread(..., IMREAD_UNCHANGED)` returns them, at about half its
//! time (the `png` crate inflates with `fdeflate`): reading a recording's 16-bit depth and colour
//! PNGs is the largest cost of stabilising one after the video encoder.
//!
//! The layout is OpenCV's: gray stays one channel (8 or 16 bits, below 8 bits scaled to 8), colour
//! is BGR, and a frame with alpha (gray or colour with alpha, or a colour or palette image with a
//! transparent colour) is BGRA; a gray image's transparent value is ignored, as OpenCV ignores it.

use std::io::Cursor;

use png::{ColorType, Transformations};

use crate::error::{Error, Result};
use crate::motion::MAX_PIXELS;

/// A decoded frame's samples, row-major, `channels` a pixel.
#[derive(Debug, Clone, PartialEq)]
pub enum Samples {
    U8(Vec<u8>),
    U16(Vec<u16>),
}

/// A decoded frame: `rows` × `cols` pixels of `channels` (1, 3 or 4) samples.
#[derive(Debug, Clone, PartialEq)]
pub struct Decoded {
    pub rows: usize,
    pub cols: usize,
    pub channels: usize,
    pub samples: Samples,
}

/// Decodes a PNG file's bytes (its first frame, for an animated one).
///
/// # Errors
/// [`Error::Undecodable`] for bytes that are not a whole PNG, naming what the decoder found;
/// [`Error::TooLarge`] for a frame of more than [`MAX_PIXELS`] pixels, before it is inflated.
pub fn decode_png(bytes: &[u8]) -> Result<Decoded> {
    let undecodable = |e: png::DecodingError| Error::Undecodable {
        what: "PNG",
        why: e.to_string(),
    };
    let mut decoder = png::Decoder::new(Cursor::new(bytes));
    // Palettes become RGB(A) and gray below 8 bits is scaled to 8; 16 bits stay 16.
    decoder.set_transformations(Transformations::EXPAND);
    let mut reader = decoder.read_info().map_err(undecodable)?;
    let info = reader.info();
    let (rows, cols) = (info.height as usize, info.width as usize);
    if rows.saturating_mul(cols) > MAX_PIXELS {
        return Err(Error::TooLarge {
            max: MAX_PIXELS,
            rows,
            cols,
        });
    }
    let channels = match info.color_type {
        ColorType::Grayscale => 1,
        ColorType::Rgb | ColorType::Indexed if info.trns.is_none() => 3,
        ColorType::Rgb | ColorType::Indexed | ColorType::GrayscaleAlpha | ColorType::Rgba => 4,
    };
    let mut buffer = vec![0u8; reader.output_buffer_size().unwrap_or(0)];
    let frame = reader.next_frame(&mut buffer).map_err(undecodable)?;
    buffer.truncate(frame.buffer_size());
    let decoded = frame.color_type.samples();
    let samples = if frame.bit_depth == png::BitDepth::Sixteen {
        let values = buffer
            .chunks_exact(2)
            .map(|b| u16::from_be_bytes([b[0], b[1]]))
            .collect();
        Samples::U16(arrange(values, decoded, channels))
    } else {
        Samples::U8(arrange(buffer, decoded, channels))
    };
    Ok(Decoded {
        rows,
        cols,
        channels,
        samples,
    })
}

/// A decoded frame's samples (gray, gray + alpha, RGB or RGBA: `decoded` a pixel) as `channels`
/// of gray, BGR or BGRA.
fn arrange<T: Copy>(mut samples: Vec<T>, decoded: usize, channels: usize) -> Vec<T> {
    match (decoded, channels) {
        (1, 1) => samples,
        (3, 3) | (4, 4) => {
            for pixel in samples.chunks_exact_mut(decoded) {
                pixel.swap(0, 2);
            }
            samples
        }
        // Gray with alpha: the alpha dropped (a transparent value OpenCV ignores) or the gray
        // spread over B, G and R.
        (2, 1) => samples.iter().step_by(2).copied().collect(),
        (2, 4) => samples
            .chunks_exact(2)
            .flat_map(|p| [p[0], p[0], p[0], p[1]])
            .collect(),
        _ => unreachable!("PNG decodes {decoded} samples a pixel for {channels} channels"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn encode(
        width: u32,
        height: u32,
        color: ColorType,
        depth: png::BitDepth,
        data: &[u8],
        edit: impl FnOnce(&mut png::Encoder<'_, &mut Vec<u8>>),
    ) -> Vec<u8> {
        let mut bytes = Vec::new();
        {
            let mut encoder = png::Encoder::new(&mut bytes, width, height);
            encoder.set_color(color);
            encoder.set_depth(depth);
            edit(&mut encoder);
            let mut writer = encoder.write_header().unwrap();
            writer.write_image_data(data).unwrap();
        }
        bytes
    }

    #[test]
    fn sixteen_bit_gray_is_native_endian_and_as_written() {
        let values: [u16; 6] = [0, 1, 256, 4095, 40000, 65535];
        let data: Vec<u8> = values.iter().flat_map(|v| v.to_be_bytes()).collect();
        let bytes = encode(
            3,
            2,
            ColorType::Grayscale,
            png::BitDepth::Sixteen,
            &data,
            |_| {},
        );
        let frame = decode_png(&bytes).unwrap();
        assert_eq!((frame.rows, frame.cols, frame.channels), (2, 3, 1));
        assert_eq!(frame.samples, Samples::U16(values.to_vec()));
    }

    #[test]
    fn colour_is_bgr_and_alpha_kept() {
        let rgb = [1u8, 2, 3, 4, 5, 6];
        let frame = decode_png(&encode(
            2,
            1,
            ColorType::Rgb,
            png::BitDepth::Eight,
            &rgb,
            |_| {},
        ))
        .unwrap();
        assert_eq!(frame.channels, 3);
        assert_eq!(frame.samples, Samples::U8(vec![3, 2, 1, 6, 5, 4]));
        let ga = [7u8, 200, 9, 100];
        let frame = decode_png(&encode(
            2,
            1,
            ColorType::GrayscaleAlpha,
            png::BitDepth::Eight,
            &ga,
            |_| {},
        ))
        .unwrap();
        assert_eq!(frame.channels, 4);
        assert_eq!(frame.samples, Samples::U8(vec![7, 7, 7, 200, 9, 9, 9, 100]));
    }

    #[test]
    fn a_palette_expands_and_gray_transparency_is_ignored() {
        let palette = encode(
            2,
            1,
            ColorType::Indexed,
            png::BitDepth::Eight,
            &[1, 0],
            |e| {
                e.set_palette(vec![10, 20, 30, 40, 50, 60]);
            },
        );
        assert_eq!(
            decode_png(&palette).unwrap().samples,
            // Index 1, then index 0, each BGR.
            Samples::U8(vec![60, 50, 40, 30, 20, 10])
        );
        let keyed = encode(
            2,
            1,
            ColorType::Grayscale,
            png::BitDepth::Eight,
            &[3, 4],
            |e| {
                e.set_trns(vec![0, 3]);
            },
        );
        let frame = decode_png(&keyed).unwrap();
        assert_eq!(
            (frame.channels, frame.samples),
            (1, Samples::U8(vec![3, 4]))
        );
    }

    #[test]
    fn bytes_that_are_not_a_whole_png_are_an_error() {
        let bytes = encode(
            4,
            4,
            ColorType::Grayscale,
            png::BitDepth::Eight,
            &[9; 16],
            |_| {},
        );
        for broken in [
            &bytes[..20],
            &bytes[..bytes.len() - 20],
            b"not a png".as_slice(),
        ] {
            let err = decode_png(broken).unwrap_err();
            assert!(
                matches!(err, Error::Undecodable { what: "PNG", .. }),
                "{err}"
            );
        }
    }
}
