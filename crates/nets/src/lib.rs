//! The learned depth estimators of the paper's comparison and everything needed to train and judge
//! them: the networks (Pix2Pix's U-Net, Pix2Pix with flow pixels, CycleGAN's ResNet generators, the
//! paper's flow-attention U-Net with its ablation switches), the PatchGAN and perceptual
//! discriminators, the losses of eq. 3-6, the training steps, the weights/checkpoint file format, the
//! input encoding shared by training and inference, the depth targets' encoding (`linear`, the
//! paper's, or `log`; [`DepthEncoding`]) that training encodes by and inference decodes by, and the
//! metrics of eq. 7-9 with an error-by-distance profile; and, for the paper's
//! inference-time comparison (Tables 3 and 4) only, the three networks simrun does not fly (`zoo`).
//!
//! Built on burn with its Flex CPU backend. Model code takes a `burn::tensor::Device`, so the same code
//! runs on another burn backend (CUDA, wgpu) when the crate is built with that backend's feature.
//!
//! This crate knows images, flow fields and tensors. It must not know the simulator, the harness, the
//! planner or the dataset's files: callers hand it pixels.

pub mod config;
pub mod cycle;
pub mod disc;
pub mod estimator;
pub mod fast;
pub mod input;
pub mod io;
pub mod loss;
pub mod metrics;
pub mod model;
pub mod train;
pub mod unet;
pub mod zoo;

pub use burn;
pub use config::{DepthEncoding, ModelKind, NetConfig};
pub use estimator::Estimator;
pub use metrics::{DepthMetrics, MetricsAcc};
pub use model::Generator;

use std::path::PathBuf;

/// Errors of building, loading, running or training a network.
#[derive(Debug, thiserror::Error)]
pub enum NetError {
    #[error("bad network configuration: {0}")]
    Config(String),
    #[error("weights file {path}: {problem}")]
    Weights { path: PathBuf, problem: String },
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("network input: {0}")]
    Input(String),
    #[error("burn: {0}")]
    Burn(String),
}

/// The CPU device of the Flex backend.
pub fn cpu() -> burn::tensor::Device {
    burn::tensor::Device::flex()
}
