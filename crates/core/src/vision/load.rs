//! Image loading: PNG or JPEG files decoded into 8-bit RGB, refused with the
//! file named when they cannot serve (undecodable, greyscale, wrong size).

use std::path::Path;

use std::io::Cursor;

use image::{DynamicImage, ImageFormat, ImageReader, Limits, RgbImage};

use crate::error::{Error, ImageError, ImageProblem, ImageSource, Result};

/// Decodes a PNG or JPEG file into 8-bit RGB, checking it against the camera's
/// size when one is given. Greyscale images are refused: they carry no hue.
///
/// ```
/// use seadock_core::Error;
/// use seadock_core::error::ImageProblem;
/// use seadock_core::vision::load_image;
///
/// let dir = std::env::temp_dir().join(format!("seadock-doc-{}", std::process::id()));
/// std::fs::create_dir_all(&dir).unwrap();
/// let (colour, grey) = (dir.join("colour.png"), dir.join("grey.png"));
/// image::RgbImage::new(64, 48).save(&colour).unwrap();
/// image::GrayImage::new(64, 48).save(&grey).unwrap();
///
/// assert_eq!(load_image(&colour, Some((64, 48)))?.width(), 64);
/// match load_image(&colour, Some((640, 480))) {
///     Err(Error::Image(e)) => assert_eq!(e.problem, ImageProblem::Size { expected: (640, 480), found: (64, 48) }),
///     other => panic!("{other:?}"),
/// }
/// let err = load_image(&grey, None).unwrap_err();
/// assert!(err.to_string().contains("grey.png: greyscale"), "{err}");
/// std::fs::remove_dir_all(&dir).unwrap();
/// # Ok::<(), seadock_core::Error>(())
/// ```
pub fn load_image(path: &Path, expected: Option<(u32, u32)>) -> Result<RgbImage> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    decode_image(&bytes, path, expected)
}

/// [`load_image`] on a file's bytes already read; `path` only names the file
/// in errors. The size is read from the header and checked before any pixel
/// is decoded, so a header claiming a huge image allocates nothing, and
/// the decoder is held to that size.
pub fn decode_image(bytes: &[u8], path: &Path, expected: Option<(u32, u32)>) -> Result<RgbImage> {
    let refuse = |problem| ImageError {
        image: ImageSource::File(path.to_path_buf()),
        problem,
    };
    let decode_error =
        |e: image::ImageError| refuse(ImageProblem::Decode(e.to_string().replace('\n', " ")));
    let reader = || {
        ImageReader::new(Cursor::new(bytes))
            .with_guessed_format()
            .map_err(|e| Error::io(path, e))
    };
    let found = reader()?.into_dimensions().map_err(decode_error)?;
    if let Some(expected) = expected
        && found != expected
    {
        return Err(refuse(ImageProblem::Size { expected, found }).into());
    }
    let mut reader = reader()?;
    // The JPEG decoder fills whatever a truncated file lacks with grey and
    // reports success: a file cut short must be refused here instead.
    if reader.format() == Some(ImageFormat::Jpeg) {
        jpeg_complete(bytes).map_err(|m| refuse(ImageProblem::Decode(m.into())))?;
    }
    let mut limits = Limits::default();
    limits.max_image_width = Some(found.0);
    limits.max_image_height = Some(found.1);
    reader.limits(limits);
    let image = reader.decode().map_err(decode_error)?;
    if !image.color().has_color() {
        return Err(refuse(ImageProblem::Greyscale).into());
    }
    Ok(match image {
        DynamicImage::ImageRgb8(rgb) => rgb,
        other => other.to_rgb8(),
    })
}

/// Checks that a JPEG stream runs from its start-of-image marker through its
/// segments and entropy-coded scans to an end-of-image marker (ITU-T T.81,
/// annex B), without decoding it: what a file cut short lacks.
fn jpeg_complete(data: &[u8]) -> std::result::Result<(), &'static str> {
    const TRUNCATED: &str = "truncated JPEG: the file ends before its end-of-image marker";
    if !data.starts_with(&[0xFF, 0xD8]) {
        return Err("not a JPEG stream: no start-of-image marker");
    }
    let mut i = 2;
    loop {
        // A marker is 0xFF, any number of 0xFF fill bytes, then its code.
        if data.get(i) != Some(&0xFF) {
            return Err(if i >= data.len() {
                TRUNCATED
            } else {
                "corrupt JPEG: a segment does not start with a marker"
            });
        }
        while data.get(i) == Some(&0xFF) {
            i += 1;
        }
        let Some(&code) = data.get(i) else {
            return Err(TRUNCATED);
        };
        i += 1;
        match code {
            0xD9 => return Ok(()),
            // Restart markers and TEM stand alone, without a length.
            0xD0..=0xD7 | 0x01 => continue,
            _ => {}
        }
        let length = match data.get(i..i + 2) {
            Some(&[hi, lo]) => usize::from(u16::from_be_bytes([hi, lo])),
            _ => return Err(TRUNCATED),
        };
        if length < 2 {
            return Err("corrupt JPEG: a segment shorter than its length field");
        }
        i += length;
        if i > data.len() {
            return Err(TRUNCATED);
        }
        if code == 0xDA {
            // The scan's entropy-coded data runs to the next marker other
            // than a stuffed 0xFF00 or a restart marker.
            loop {
                let Some(offset) = data[i..].iter().position(|&b| b == 0xFF) else {
                    return Err(TRUNCATED);
                };
                i += offset;
                match data.get(i + 1) {
                    None => return Err(TRUNCATED),
                    Some(0x00 | 0xD0..=0xD7 | 0xFF) => i += 1,
                    Some(_) => break,
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn jpeg() -> Vec<u8> {
        let image = RgbImage::from_fn(64, 48, |x, y| {
            image::Rgb([(x * 4) as u8, (y * 5) as u8, 90])
        });
        let mut bytes = Vec::new();
        image
            .write_to(&mut Cursor::new(&mut bytes), ImageFormat::Jpeg)
            .unwrap();
        bytes
    }

    #[test]
    fn a_whole_jpeg_is_complete_and_every_cut_is_not() {
        let bytes = jpeg();
        assert_eq!(jpeg_complete(&bytes), Ok(()));
        // Trailing bytes after the end of the image are what some cameras
        // write: still complete.
        let mut padded = bytes.clone();
        padded.extend_from_slice(&[0, 0, 0]);
        assert_eq!(jpeg_complete(&padded), Ok(()));
        for cut in 0..bytes.len() {
            assert!(
                jpeg_complete(&bytes[..cut]).is_err(),
                "cut at {cut} of {}",
                bytes.len()
            );
        }
    }
}
