//! Image loading: PNG or JPEG files decoded into 8-bit RGB, refused with the
//! file named when they cannot serve (undecodable, greyscale, wrong size).

use std::path::Path;

use image::{DynamicImage, ImageReader, RgbImage};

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
    let refuse = |problem| ImageError {
        image: ImageSource::File(path.to_path_buf()),
        problem,
    };
    let reader = ImageReader::open(path)
        .map_err(|e| Error::io(path, e))?
        .with_guessed_format()
        .map_err(|e| Error::io(path, e))?;
    let image = reader
        .decode()
        .map_err(|e| refuse(ImageProblem::Decode(e.to_string().replace('\n', " "))))?;
    if !image.color().has_color() {
        return Err(refuse(ImageProblem::Greyscale).into());
    }
    let found = (image.width(), image.height());
    if let Some(expected) = expected
        && found != expected
    {
        return Err(refuse(ImageProblem::Size { expected, found }).into());
    }
    Ok(match image {
        DynamicImage::ImageRgb8(rgb) => rgb,
        other => other.to_rgb8(),
    })
}
