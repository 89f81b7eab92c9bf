//! Grey images: the input of the flow estimator.

use crate::error::{FlowError, check_len};

/// A single-channel image, row-major, `f32` samples.
///
/// The estimator is tuned (like OpenCV's) for samples on the 0..=255 scale of
/// an 8-bit image: the solver's regulariser is an absolute constant, so an
/// image scaled to 0..=1 gives slightly different flow in textureless areas.
/// [`GrayImage::from_u8`] keeps that scale.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct GrayImage {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// `width * height` samples, row-major.
    pub data: Vec<f32>,
}

impl GrayImage {
    /// An image of zeros.
    pub fn new(width: usize, height: usize) -> Self {
        Self {
            width,
            height,
            data: vec![0.0; width * height],
        }
    }

    /// Wraps `f32` samples; fails when the length is not `width * height`.
    pub fn from_f32(width: usize, height: usize, data: Vec<f32>) -> Result<Self, FlowError> {
        check_len(data.len(), width, height, 1)?;
        Ok(Self {
            width,
            height,
            data,
        })
    }

    /// Converts 8-bit samples (values stay on the 0..=255 scale).
    pub fn from_u8(width: usize, height: usize, data: &[u8]) -> Result<Self, FlowError> {
        check_len(data.len(), width, height, 1)?;
        Ok(Self {
            width,
            height,
            data: data.iter().map(|&v| f32::from(v)).collect(),
        })
    }

    /// Converts interleaved 8-bit RGB to grey the way OpenCV's
    /// `cvtColor(RGB2GRAY)` does for 8-bit images:
    /// `round(0.299 R + 0.587 G + 0.114 B)` in 14-bit fixed point.
    pub fn from_rgb8(width: usize, height: usize, rgb: &[u8]) -> Result<Self, FlowError> {
        check_len(rgb.len(), width, height, 3)?;
        Ok(Self {
            width,
            height,
            data: rgb
                .chunks_exact(3)
                .map(|p| f32::from(rgb_to_gray_u8(p[0], p[1], p[2])))
                .collect(),
        })
    }

    /// Copies `src` into this image, reusing its allocation.
    pub fn copy_from_u8(
        &mut self,
        width: usize,
        height: usize,
        src: &[u8],
    ) -> Result<(), FlowError> {
        check_len(src.len(), width, height, 1)?;
        self.width = width;
        self.height = height;
        self.data.clear();
        self.data.extend(src.iter().map(|&v| f32::from(v)));
        Ok(())
    }

    /// Sample at (col, row); panics when out of range.
    #[inline]
    pub fn get(&self, col: usize, row: usize) -> f32 {
        self.data[row * self.width + col]
    }
}

/// OpenCV's 8-bit RGB to grey conversion (coefficients 0.299, 0.587, 0.114 in
/// 14-bit fixed point, rounded).
#[inline]
pub fn rgb_to_gray_u8(r: u8, g: u8, b: u8) -> u8 {
    const R: u32 = 4899; // round(0.299 * 16384)
    const G: u32 = 9617; // round(0.587 * 16384)
    const B: u32 = 1868; // round(0.114 * 16384)
    let v = (u32::from(r) * R + u32::from(g) * G + u32::from(b) * B + (1 << 13)) >> 14;
    v.min(255) as u8
}
