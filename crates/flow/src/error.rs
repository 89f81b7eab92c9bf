//! Error type of the crate.

use std::path::PathBuf;

/// Everything that can go wrong in this crate.
#[derive(Debug, thiserror::Error)]
pub enum FlowError {
    /// The two input images (or an image and a flow field) differ in size.
    #[error("size mismatch: {what} is {got_w}x{got_h}, expected {want_w}x{want_h}")]
    SizeMismatch {
        /// What was compared.
        what: &'static str,
        /// Width found.
        got_w: usize,
        /// Height found.
        got_h: usize,
        /// Width expected.
        want_w: usize,
        /// Height expected.
        want_h: usize,
    },
    /// A buffer's length does not match the width and height given with it.
    #[error("buffer length {len} does not match {width}x{height}x{channels}")]
    BadBufferLength {
        /// Length of the buffer.
        len: usize,
        /// Width given.
        width: usize,
        /// Height given.
        height: usize,
        /// Channels per pixel expected.
        channels: usize,
    },
    /// An image or field with zero width or height.
    #[error("empty image ({width}x{height})")]
    Empty {
        /// Width given.
        width: usize,
        /// Height given.
        height: usize,
    },
    /// A parameter is outside its valid range.
    #[error("invalid parameter: {0}")]
    InvalidParam(String),
    /// A file is not in the expected format.
    #[error("bad format in {path}: {msg}")]
    Format {
        /// File concerned.
        path: PathBuf,
        /// What is wrong.
        msg: String,
    },
    /// I/O failure.
    #[error("I/O error on {path}: {source}")]
    Io {
        /// File concerned.
        path: PathBuf,
        /// Underlying error.
        source: std::io::Error,
    },
    /// PNG decoding failure.
    #[error("PNG decoding error in {path}: {source}")]
    PngDecode {
        /// File concerned.
        path: PathBuf,
        /// Underlying error.
        source: png::DecodingError,
    },
    /// PNG encoding failure.
    #[error("PNG encoding error in {path}: {source}")]
    PngEncode {
        /// File concerned.
        path: PathBuf,
        /// Underlying error.
        source: png::EncodingError,
    },
}

pub(crate) fn check_len(
    len: usize,
    width: usize,
    height: usize,
    channels: usize,
) -> Result<(), FlowError> {
    if width == 0 || height == 0 {
        return Err(FlowError::Empty { width, height });
    }
    if width
        .checked_mul(height)
        .and_then(|n| n.checked_mul(channels))
        != Some(len)
    {
        return Err(FlowError::BadBufferLength {
            len,
            width,
            height,
            channels,
        });
    }
    Ok(())
}
