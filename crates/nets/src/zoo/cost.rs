//! Parameter and multiply-accumulate counts, layer by layer, mirroring how each network is built.
//!
//! Counts convolutions' and fully connected layers' multiply-accumulates (MACs) only: batch and
//! instance norm, activations, pooling and additions are a few operations per activation and are
//! left out, as the usual MAC counters (fvcore, thop) do. Parameters are the trainable ones (weights,
//! biases, norm scales and shifts), as published counts are; batch norm's running means and variances
//! are kept apart (`buffers`): burn's `num_params` counts them too, and the tests hold
//! `params + buffers` to the built modules' `num_params`.

/// A running count while walking a network's layers; `shape` is the current activation `(c, h, w)`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Cost {
    pub params: u64,
    pub macs: u64,
    /// Running statistics (not trained, not in published counts).
    pub buffers: u64,
}

impl Cost {
    /// A `k x k` convolution with `stride` and zero padding `pad`; returns the output size.
    #[allow(clippy::too_many_arguments)] // a layer's whole shape, flat, reads best at the call sites
    pub fn conv(
        &mut self,
        cin: usize,
        cout: usize,
        k: usize,
        stride: usize,
        pad: usize,
        bias: bool,
        (h, w): (usize, usize),
    ) -> (usize, usize) {
        let oh = (h + 2 * pad - k) / stride + 1;
        let ow = (w + 2 * pad - k) / stride + 1;
        let weights = (cin * cout * k * k) as u64;
        self.params += weights + if bias { cout as u64 } else { 0 };
        self.macs += weights * (oh * ow) as u64;
        (oh, ow)
    }

    /// A `k x k` transposed convolution with `stride`, padding `pad` and output padding `pad_out`
    /// (with bias); returns the output size. Every input pixel is multiplied by the whole kernel.
    #[allow(clippy::too_many_arguments)]
    pub fn convt(
        &mut self,
        cin: usize,
        cout: usize,
        k: usize,
        stride: usize,
        pad: usize,
        pad_out: usize,
        (h, w): (usize, usize),
    ) -> (usize, usize) {
        let oh = (h - 1) * stride + k + pad_out - 2 * pad;
        let ow = (w - 1) * stride + k + pad_out - 2 * pad;
        let weights = (cin * cout * k * k) as u64;
        self.params += weights + cout as u64;
        self.macs += weights * (h * w) as u64;
        (oh, ow)
    }

    /// A fully connected layer with bias.
    pub fn linear(&mut self, din: usize, dout: usize) {
        self.params += (din * dout + dout) as u64;
        self.macs += (din * dout) as u64;
    }

    /// A batch norm: per-channel scale and shift, and the running mean and variance.
    pub fn batch_norm(&mut self, c: usize) {
        self.params += 2 * c as u64;
        self.buffers += 2 * c as u64;
    }

    /// An instance norm with per-channel scale and shift (no running statistics).
    pub fn instance_norm(&mut self, c: usize) {
        self.params += 2 * c as u64;
    }

    /// Giga-MACs, for tables.
    pub fn gmacs(&self) -> f64 {
        self.macs as f64 / 1e9
    }

    /// Millions of parameters, for tables.
    pub fn mparams(&self) -> f64 {
        self.params as f64 / 1e6
    }
}

/// 2x2 (or `k`, `stride`, `pad`) max pooling's output size.
pub fn pool(k: usize, stride: usize, pad: usize, (h, w): (usize, usize)) -> (usize, usize) {
    (
        (h + 2 * pad - k) / stride + 1,
        (w + 2 * pad - k) / stride + 1,
    )
}
