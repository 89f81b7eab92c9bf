//! Dense optical flow for the simrun harness.
//!
//! This crate owns everything about optical flow and nothing else; it knows
//! nothing about the simulator:
//!
//! * [`Farneback`]: Farnebäck's two-frame polynomial-expansion flow
//!   (Farnebäck 2003), matching OpenCV's `calcOpticalFlowFarneback` in
//!   parameters and results, with reusable buffers.
//! * [`ground_truth_flow`]: the true flow of every pixel from a planar depth
//!   image and two pinhole camera poses.
//! * Tools: the flow of two PNG files ([`files`]), Middlebury `.flo` read/write ([`flo`]), colour-wheel and
//!   magnitude visualisation to PNG and grey PNG reading ([`vis`]), and the
//!   scaling of a field to a network's `[-1, 1]` input
//!   ([`FlowField::normalized_planar_into`]).
#![forbid(unsafe_code)]
#![warn(missing_docs)]

mod error;
mod farneback;
mod field;
pub mod files;
pub mod flo;
mod ground_truth;
mod image;
pub mod vis;

pub use error::FlowError;
pub use farneback::{Farneback, FarnebackParams, Pixel};
pub use field::{EpeStats, FlowField};
pub use ground_truth::{CameraPose, Pinhole, ground_truth_flow, ground_truth_flow_into};
pub use image::{GrayImage, rgb_to_gray_u8};
