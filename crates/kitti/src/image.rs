//! Camera images: KITTI stores 8-bit PNGs (RGB for cameras 2 and 3, grey for 0
//! and 1). Decoding goes through the `image` crate; anything that is not a
//! complete PNG is an error naming the file.

use std::path::Path;

use fusenav_core::ImageSize;
use image::{ImageFormat, ImageReader, RgbImage};

use crate::error::{KittiError, Result};

const PNG_SIGNATURE: &[u8; 8] = b"\x89PNG\r\n\x1a\n";

/// The largest image file read: a KITTI PNG (1242x375 RGB) is under 1 MB,
/// so 64 MB is far beyond any camera's; a larger file (a huge sparse one) is
/// refused before a buffer is allocated for it.
pub const MAX_IMAGE_BYTES: u64 = 64 << 20;

fn image_error(path: &Path, reason: impl ToString) -> KittiError {
    KittiError::Image {
        path: path.to_path_buf(),
        reason: reason.to_string(),
    }
}

fn check_signature(path: &Path, bytes: &[u8]) -> Result<()> {
    if bytes.starts_with(PNG_SIGNATURE) {
        Ok(())
    } else if bytes.is_empty() {
        Err(image_error(path, "the file is empty"))
    } else {
        Err(image_error(
            path,
            "the file does not start with the PNG signature",
        ))
    }
}

/// Checks the chunks the decoder would trust: a `PLTE` must hold whole
/// RGB entries. The `png` decoder (0.18) accepts any length of 3..=768
/// and then indexes past the end of a palette of 4, 7, ... bytes when it
/// expands an indexed image (a panic the fuzz driver found).
fn check_chunks(path: &Path, bytes: &[u8]) -> Result<()> {
    let mut at = PNG_SIGNATURE.len();
    while let Some(head) = bytes.get(at..at + 8) {
        let len = u32::from_be_bytes([head[0], head[1], head[2], head[3]]) as usize;
        if &head[4..8] == b"PLTE" && len % 3 != 0 {
            return Err(image_error(
                path,
                format!("its PLTE chunk of {len} bytes is not a whole number of RGB entries"),
            ));
        }
        if &head[4..8] == b"IEND" {
            break;
        }
        at = at.saturating_add(12).saturating_add(len);
    }
    Ok(())
}

/// Decodes PNG bytes as they are stored (any colour type), with the
/// checks and limits of [`decode_png`].
pub fn decode_png_any(path: &Path, bytes: &[u8]) -> Result<image::DynamicImage> {
    check_signature(path, bytes)?;
    check_chunks(path, bytes)?;
    let mut reader = ImageReader::with_format(std::io::Cursor::new(bytes), ImageFormat::Png);
    // KITTI images are about 0.5 MP; refuse absurd headers before allocating.
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(16_384);
    limits.max_image_height = Some(16_384);
    limits.max_alloc = Some(1 << 30);
    reader.limits(limits);
    reader.decode().map_err(|e| image_error(path, e))
}

/// Decodes PNG bytes to RGB (grey images are expanded).
pub fn decode_png(path: &Path, bytes: &[u8]) -> Result<RgbImage> {
    Ok(decode_png_any(path, bytes)?.into_rgb8())
}

/// Reads a PNG file (at most [`MAX_IMAGE_BYTES`]), naming it in the error.
pub fn read_png_bytes(path: &Path) -> Result<Vec<u8>> {
    crate::error::read_capped(path, MAX_IMAGE_BYTES, "PNG image")
}

/// Reads and decodes a PNG image.
pub fn read_image(path: &Path) -> Result<RgbImage> {
    decode_png(path, &read_png_bytes(path)?)
}

/// The size of a PNG image from its header, without decoding the pixels.
pub fn image_size(path: &Path) -> Result<ImageSize> {
    use std::io::Read;
    let mut head = Vec::with_capacity(24);
    let file = std::fs::File::open(path).map_err(|e| KittiError::io(path, e))?;
    file.take(24)
        .read_to_end(&mut head)
        .map_err(|e| KittiError::io(path, e))?;
    png_size(path, &head)
}

/// The size a PNG's header gives (its first 24 bytes suffice).
pub fn png_size(path: &Path, head: &[u8]) -> Result<ImageSize> {
    let n = head.len().min(24);
    let head = &head[..n];
    check_signature(path, head)?;
    if n < 24 || &head[12..16] != b"IHDR" {
        return Err(image_error(path, "the PNG header is truncated"));
    }
    let width = u32::from_be_bytes([head[16], head[17], head[18], head[19]]);
    let height = u32::from_be_bytes([head[20], head[21], head[22], head[23]]);
    if width == 0 || height == 0 {
        return Err(image_error(path, "the PNG header gives a zero size"));
    }
    Ok(ImageSize::new(width, height))
}

/// Writes an RGB image as PNG, atomically.
pub fn write_png(path: &Path, image: &RgbImage) -> Result<()> {
    fusenav_core::atomic::write_with(path, |out| {
        image
            .write_to(out, ImageFormat::Png)
            .map_err(std::io::Error::other)
    })
    .map_err(|e| KittiError::io(path, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn png_bytes(width: u32, height: u32) -> Vec<u8> {
        let img = RgbImage::from_fn(width, height, |x, y| image::Rgb([x as u8, y as u8, 7]));
        let mut bytes = Vec::new();
        img.write_to(&mut std::io::Cursor::new(&mut bytes), ImageFormat::Png)
            .unwrap();
        bytes
    }

    #[test]
    fn decodes_what_it_wrote() {
        let img = decode_png(Path::new("a.png"), &png_bytes(5, 3)).unwrap();
        assert_eq!(img.dimensions(), (5, 3));
        assert_eq!(img.get_pixel(4, 2).0, [4, 2, 7]);
    }

    #[test]
    fn truncated_and_foreign_bytes_are_errors() {
        let bytes = png_bytes(40, 30);
        let err = decode_png(Path::new("t.png"), &bytes[..bytes.len() / 2]).unwrap_err();
        assert!(
            err.to_string()
                .starts_with("t.png: not a readable PNG image"),
            "{err}"
        );
        let err = decode_png(Path::new("j.png"), b"\xff\xd8\xff\xe0 jpeg").unwrap_err();
        assert_eq!(
            err.to_string(),
            "j.png: not a readable PNG image: the file does not start with the PNG signature"
        );
    }
}
