//! File input/output shared by the subcommands: image decoding into greyscale buffers, PNG
//! encoding, and atomic writes (a file is either completely written or left as it was).

use std::path::Path;

use anyhow::{Context, Result, bail};
use touchdown_core::image::GrayImage;

/// Largest image we agree to decode (pixels). 20000×20000 = 4e8 is refused with a clear
/// message rather than exhausting memory; the vision stack targets camera frames.
pub const MAX_IMAGE_PIXELS: u64 = 100_000_000;

/// Decodes an image file (PNG, JPEG; 8/16-bit, grey, RGB, RGBA, palette) to 8-bit grey with
/// OpenCV's weights (0.299 R + 0.587 G + 0.114 B), as `cv2.imread(..., IMREAD_GRAYSCALE)`.
pub fn load_gray(path: &Path) -> Result<GrayImage> {
    let bytes = std::fs::read(path).with_context(|| format!("cannot read image {}", path.display()))?;
    decode_gray(&bytes).with_context(|| format!("cannot decode image {}", path.display()))
}

/// Decodes image bytes to 8-bit grey (see [`load_gray`]).
pub fn decode_gray(bytes: &[u8]) -> Result<GrayImage> {
    if bytes.is_empty() {
        bail!("file is empty");
    }
    let reader = image::ImageReader::new(std::io::Cursor::new(bytes))
        .with_guessed_format()
        .context("cannot guess the image format")?;
    let (w, h) = reader.into_dimensions().context("cannot read the image header")?;
    if (w as u64) * (h as u64) > MAX_IMAGE_PIXELS {
        bail!("image is {w}×{h}, larger than the {MAX_IMAGE_PIXELS}-pixel limit");
    }
    if w == 0 || h == 0 {
        bail!("image has zero size ({w}×{h})");
    }
    let mut reader = image::ImageReader::new(std::io::Cursor::new(bytes)).with_guessed_format()?;
    let mut limits = image::Limits::default();
    limits.max_alloc = Some(MAX_IMAGE_PIXELS * 8);
    reader.limits(limits);
    let img = reader.decode().context("decoding failed")?;
    let gray = match img {
        image::DynamicImage::ImageLuma8(g) => g.into_raw(),
        other => {
            let rgb = other.to_rgb8();
            rgb.pixels()
                .map(|p| {
                    // OpenCV's fixed-point RGB→grey: (R*4899 + G*9617 + B*1868 + 8192) >> 14
                    let [r, g, b] = p.0;
                    ((r as u32 * 4899 + g as u32 * 9617 + b as u32 * 1868 + 8192) >> 14) as u8
                })
                .collect()
        }
    };
    Ok(GrayImage::from_vec(w as usize, h as usize, gray)?)
}

/// Encodes a grey image as PNG bytes.
pub fn encode_png(img: &GrayImage) -> Result<Vec<u8>> {
    let mut out = Vec::new();
    let buf = image::GrayImage::from_raw(img.width() as u32, img.height() as u32, img.data().to_vec())
        .context("image buffer size mismatch")?;
    buf.write_to(&mut std::io::Cursor::new(&mut out), image::ImageFormat::Png)?;
    Ok(out)
}

/// Writes a grey image as a PNG file, atomically.
pub fn save_png(path: &Path, img: &GrayImage) -> Result<()> {
    write_atomic(path, &encode_png(img)?)
}

/// Writes `bytes` to `path` through a temporary file in the same directory and a rename, so that
/// an existing file is never left half-written.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create directory {}", dir.display()))?;
    let name = path.file_name().with_context(|| format!("{} is not a file path", path.display()))?;
    let tmp = dir.join(format!(".{}.tmp{}", name.to_string_lossy(), std::process::id()));
    std::fs::write(&tmp, bytes).with_context(|| format!("cannot write {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("cannot move {} into place", path.display()))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn png_round_trip_and_bad_bytes() {
        let mut img = GrayImage::new(7, 3, 10);
        img.set(6, 2, 200);
        let back = decode_gray(&encode_png(&img).unwrap()).unwrap();
        assert_eq!(back, img);
        assert!(decode_gray(&[]).is_err());
        assert!(decode_gray(b"not an image at all").is_err());
        let png = encode_png(&img).unwrap();
        assert!(decode_gray(&png[..png.len() / 2]).is_err(), "truncated PNG is an error");
    }
}
