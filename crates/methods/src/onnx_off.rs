//! `onnx:MODEL.onnx` in a build without the `onnx` feature (tract): the method is known, so that the
//! registry lists it and a spec parses, but constructing it is an error that says how to build a
//! binary that runs it.

use crate::MethodError;

/// The method name prefix of an ONNX model (`onnx:model.onnx`).
pub const PREFIX: &str = "onnx:";

fn not_built(spec: &str) -> MethodError {
    MethodError::Failed {
        method: spec.to_string(),
        message: "this simrun was built without ONNX support (the `onnx` cargo feature, off by default to keep the first build short): build it with `cargo build --release -p simrun --features onnx` (or `--features full`)".into(),
    }
}

/// The `onnx:` entry's constructor: always the error above.
pub fn construct(
    spec: &str,
    _setup: &crate::Setup<'_>,
) -> Result<(crate::Factory, Option<crate::ModelFile>), MethodError> {
    Err(not_built(spec))
}

/// The `onnx:` entry's batched constructor: always the error above.
pub fn construct_batched(
    spec: &str,
    _setup: &crate::Setup<'_>,
    _asked: Option<usize>,
    _threads: usize,
) -> Result<crate::Batching, MethodError> {
    Err(not_built(spec))
}
