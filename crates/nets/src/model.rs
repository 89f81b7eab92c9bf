//! The estimator network of each method, behind one type, and its weights file.

use std::path::Path;

use burn::prelude::*;
use burn::tensor::Bytes;

use crate::NetError;
use crate::config::{ModelKind, NetConfig};
use crate::cycle::ResnetGen;
use crate::io::Container;
use crate::unet::UNet;

/// The RGB (+ flow) -> depth network of any of the four methods. Output: depth normalised to
/// `[-1, 1]` (0 m to 255 m), `[batch, 1, size, size]`.
#[derive(Module, Debug)]
pub enum Generator {
    UNet(UNet),
    Resnet(ResnetGen),
}

impl Generator {
    pub fn new(cfg: &NetConfig, device: &Device) -> Generator {
        match cfg.kind {
            ModelKind::Cyclegan => {
                Generator::Resnet(ResnetGen::new(3, 1, cfg.ngf, cfg.resnet_blocks, device))
            }
            _ => Generator::UNet(UNet::new(cfg, device)),
        }
    }

    pub fn forward(&self, image: Tensor<4>, flow: Option<Tensor<4>>) -> Tensor<4> {
        match self {
            Generator::UNet(net) => net.forward(image, flow),
            Generator::Resnet(net) => net.forward(image),
        }
    }
}

/// A module's parameters and running statistics as bytes (burn's burnpack record).
///
/// The record is taken from `module.valid()`: burn 0.22's `RunningState` (batch norm's running mean
/// and variance) keeps a training step's update pending until it is synchronised, and `into_record`
/// on a training module reads the stale value; `valid()` synchronises first.
pub fn module_to_blob<M: Module>(module: M) -> Result<Vec<u8>, NetError> {
    let bytes = module
        .valid()
        .into_record()
        .into_bytes()
        .map_err(|e| NetError::Burn(format!("cannot serialise a module: {e}")))?;
    Ok(bytes.to_vec())
}

/// Load a module's parameters from [`module_to_blob`]'s bytes into `module` (built with the same
/// configuration). `path` and `name` only label errors.
pub fn module_from_blob<M: Module>(
    module: M,
    blob: &[u8],
    path: &Path,
    name: &str,
) -> Result<M, NetError> {
    let bad = |problem: String| NetError::Weights {
        path: path.to_path_buf(),
        problem,
    };
    let record = burn::store::ModuleRecord::from_bytes(Bytes::from_bytes_vec(blob.to_vec()))
        .map_err(|e| bad(format!("blob `{name}` is not a valid record: {e}")))?;
    module
        .try_load_record(record)
        .map_err(|e| bad(format!("blob `{name}` does not fit the network: {e}")))
}

/// Write a generator's weights file.
pub fn save_generator(
    path: &Path,
    cfg: &NetConfig,
    generator: &Generator,
    meta: serde_json::Value,
) -> Result<(), NetError> {
    Container {
        config: cfg.clone(),
        meta,
        blobs: vec![("generator".into(), module_to_blob(generator.clone())?)],
    }
    .write(path)
}

/// Read a weights file (or a training checkpoint, which also holds the generator) on `device`.
pub fn load_generator(
    path: &Path,
    device: &Device,
) -> Result<(NetConfig, Generator, serde_json::Value), NetError> {
    generator_from_file(Container::read(path)?, path, device)
}

/// The generator of a parsed weights file (read from `path`, which labels errors).
pub fn generator_from_file(
    file: Container,
    path: &Path,
    device: &Device,
) -> Result<(NetConfig, Generator, serde_json::Value), NetError> {
    let blob = file.blob("generator").ok_or_else(|| NetError::Weights {
        path: path.to_path_buf(),
        problem: "holds no `generator` blob".into(),
    })?;
    let generator = module_from_blob(
        Generator::new(&file.config, device),
        blob,
        path,
        "generator",
    )?;
    Ok((file.config, generator, file.meta))
}
