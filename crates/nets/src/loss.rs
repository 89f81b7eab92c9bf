//! The training losses (paper eq. 3-6, CycleGAN's least-squares and cycle losses).

use burn::prelude::*;
use burn::tensor::activation::relu;

/// `softplus(x) = ln(1 + e^x)`, computed stably as `max(x, 0) + ln(1 + e^-|x|)`.
pub fn softplus(x: Tensor<4>) -> Tensor<4> {
    relu(x.clone()) + x.abs().neg().exp().log1p()
}

/// Binary cross-entropy of a discriminator's logits against "real" (1) or "fake" (0), averaged:
/// `-log sigmoid(x)` for real, `-log(1 - sigmoid(x))` for fake. The log-likelihood terms of eq. 3
/// and 4 with the usual sign (minimised by the discriminator; the generator minimises the "real"
/// loss of its fakes, the non-saturating form).
pub fn bce_logits(logits: Tensor<4>, real: bool) -> Tensor<1> {
    if real {
        softplus(logits.neg()).mean()
    } else {
        softplus(logits).mean()
    }
}

/// Mean absolute error (eq. 5).
pub fn l1(a: Tensor<4>, b: Tensor<4>) -> Tensor<1> {
    (a - b).abs().mean()
}

/// Least-squares GAN loss against a constant target (CycleGAN's adversarial loss).
pub fn mse_to(x: Tensor<4>, target: f32) -> Tensor<1> {
    x.sub_scalar(target).powf_scalar(2.0).mean()
}

/// The weights of eq. 6: `alpha L_CGAN + beta L_p + gamma L1` (paper: 0.5, 0.5, 100).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LossWeights {
    pub alpha: f32,
    pub beta: f32,
    pub gamma: f32,
}

impl Default for LossWeights {
    fn default() -> Self {
        LossWeights {
            alpha: 0.5,
            beta: 0.5,
            gamma: 100.0,
        }
    }
}

/// The estimator's total loss (eq. 6) from the discriminators' logits on its output. `perceptual` is
/// `None` when training without the perceptual discriminator (its term is then absent).
pub fn generator_total(
    w: LossWeights,
    cgan_fake_logits: Tensor<4>,
    perceptual_fake_logits: Option<Tensor<4>>,
    estimate: Tensor<4>,
    target: Tensor<4>,
) -> (Tensor<1>, Tensor<1>, Option<Tensor<1>>, Tensor<1>) {
    let cgan = bce_logits(cgan_fake_logits, true);
    let l1 = l1(estimate, target);
    let p = perceptual_fake_logits.map(|x| bce_logits(x, true));
    let mut total = cgan.clone().mul_scalar(w.alpha) + l1.clone().mul_scalar(w.gamma);
    if let Some(p) = &p {
        total = total + p.clone().mul_scalar(w.beta);
    }
    (total, cgan, p, l1)
}

/// A discriminator's loss on real and fake logits: half the sum of the two cross-entropies, as in
/// Pix2Pix (it slows the discriminator relative to the generator).
pub fn discriminator(real_logits: Tensor<4>, fake_logits: Tensor<4>) -> Tensor<1> {
    (bce_logits(real_logits, true) + bce_logits(fake_logits, false)).mul_scalar(0.5)
}
