//! The slow part of a flight's Dryden turbulence as standard-normal inputs,
//! so that a rare-event estimator can move it (issue #18,
//! docs/design-choices.md "Rare-event campaigns").
//!
//! The Dryden filters ([`super::dryden`]) are driven by five standard-normal
//! white-noise channels (u, v1, v2, w1, w2): five normals for the stationary
//! initial state, then five per turbulence step. Their shaping filters have
//! correlation times of seconds to minutes, so what a flight feels of the
//! turbulence is the initial state and the low-frequency content of the
//! noise — a few numbers, where the stream seed hides thousands.
//!
//! [`TurbulenceInputs`] fixes exactly those numbers and leaves the rest to
//! the stream, **without changing the turbulence's distribution**:
//! - the initial state's five normals are given directly;
//! - the noise of each channel is cut into blocks of L steps, and block j's
//!   sum is fixed to √L z_j for a given standard normal z_j. Inside the
//!   block the L normals are drawn from the stream conditioned on that sum
//!   (a discrete Brownian bridge): with m steps left and R of the sum left,
//!   n = R/m + √((m − 1)/m) ξ, ξ ~ N(0, 1), then R ← R − n, m ← m − 1.
//!
//! If z_j ~ N(0, 1), the block's normals are i.i.d. N(0, 1): the vector of
//! L i.i.d. normals is its mean direction (whose coordinate is the sum over
//! √L, a standard normal independent of the rest) plus its projection on the
//! orthogonal complement, which the bridge draws from its conditional law.
//! So a flight with inputs drawn from N(0, I) is a flight of the same
//! turbulence process; a flight with given inputs replays from them and its
//! seed. A flight that outlasts the blocks draws the rest freely.

use rand::Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

/// Noise channels of the Dryden filters: u, v1, v2, w1, w2.
pub const CHANNELS: usize = 5;

/// The given part of a flight's turbulence noise (see the module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TurbulenceInputs {
    /// The stationary initial state's normals (u, v1, v2, w1, w2).
    pub initial: [f64; CHANNELS],
    /// Turbulence steps per block, L ≥ 1.
    pub block_steps: u32,
    /// Per block, each channel's noise sum divided by √L (standard normals).
    pub blocks: Vec<[f64; CHANNELS]>,
}

impl TurbulenceInputs {
    /// The number of standard-normal inputs with `blocks` blocks.
    pub fn dimension(blocks: usize) -> usize {
        CHANNELS * (1 + blocks)
    }

    /// Inputs from `z` (length [`Self::dimension`]): the initial state, then
    /// block by block, channel by channel.
    pub fn from_normals(z: &[f64], block_steps: u32) -> Self {
        assert!(
            z.len() >= CHANNELS && z.len() % CHANNELS == 0,
            "{} turbulence inputs: a multiple of {CHANNELS}",
            z.len()
        );
        let chunk = |c: &[f64]| -> [f64; CHANNELS] { std::array::from_fn(|i| c[i]) };
        Self {
            initial: chunk(&z[..CHANNELS]),
            block_steps: block_steps.max(1),
            blocks: z[CHANNELS..].chunks(CHANNELS).map(chunk).collect(),
        }
    }
}

/// Where the noise of a flight with [`TurbulenceInputs`] stands: the step
/// count and what is left of the current block's sums.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Bridge {
    /// Turbulence steps taken.
    steps: u64,
    /// What the current block's sums still need, per channel.
    remaining: [f64; CHANNELS],
}

impl Bridge {
    /// The five noise normals of the next turbulence step, drawn from `rng`
    /// (five standard normals, in channel order, however they are used).
    pub fn next<R: Rng + ?Sized>(
        &mut self,
        inputs: &TurbulenceInputs,
        rng: &mut R,
    ) -> [f64; CHANNELS] {
        let l = u64::from(inputs.block_steps.max(1));
        let block = (self.steps / l) as usize;
        let in_block = self.steps % l;
        self.steps += 1;
        let xi: [f64; CHANNELS] = std::array::from_fn(|_| StandardNormal.sample(rng));
        let Some(z) = inputs.blocks.get(block) else {
            return xi;
        };
        if in_block == 0 {
            let root = (l as f64).sqrt();
            self.remaining = z.map(|zc| root * zc);
        }
        let m = (l - in_block) as f64; // steps left in the block, this one included
        let spread = ((m - 1.0) / m).sqrt();
        std::array::from_fn(|c| {
            let n = self.remaining[c] / m + spread * xi[c];
            self.remaining[c] -= n;
            n
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn inputs(blocks: usize, l: u32, rng: &mut ChaCha8Rng) -> TurbulenceInputs {
        let z: Vec<f64> = (0..TurbulenceInputs::dimension(blocks))
            .map(|_| StandardNormal.sample(rng))
            .collect();
        TurbulenceInputs::from_normals(&z, l)
    }

    #[test]
    fn each_block_sums_to_its_input() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let inp = inputs(3, 7, &mut rng);
        let mut bridge = Bridge::default();
        for (j, z) in inp.blocks.iter().enumerate() {
            let mut sums = [0.0; CHANNELS];
            for _ in 0..7 {
                let n = bridge.next(&inp, &mut rng);
                for c in 0..CHANNELS {
                    sums[c] += n[c];
                }
            }
            for c in 0..CHANNELS {
                // Σ n = √L z_j, to rounding.
                assert!(
                    (sums[c] - 7f64.sqrt() * z[c]).abs() < 1e-12,
                    "block {j} channel {c}: {} vs {}",
                    sums[c],
                    7f64.sqrt() * z[c]
                );
            }
        }
    }

    #[test]
    fn with_normal_inputs_the_noise_is_white_and_unit() {
        // Over many flights with z ~ N(0, I), the bridged normals must have
        // mean 0, variance 1 at every position of a block, and no
        // correlation between steps (inside a block and across blocks).
        let (l, blocks, flights) = (4u32, 2usize, 40_000);
        let steps = l as usize * blocks;
        let mut rng = ChaCha8Rng::seed_from_u64(17);
        let mut sum = vec![0.0; steps];
        let mut sq = vec![0.0; steps];
        let mut cross = vec![vec![0.0; steps]; steps];
        for _ in 0..flights {
            let inp = inputs(blocks, l, &mut rng);
            let mut bridge = Bridge::default();
            let n: Vec<f64> = (0..steps).map(|_| bridge.next(&inp, &mut rng)[2]).collect();
            for i in 0..steps {
                sum[i] += n[i];
                sq[i] += n[i] * n[i];
                for j in 0..steps {
                    cross[i][j] += n[i] * n[j];
                }
            }
        }
        let f = flights as f64;
        // 4.5 standard errors: the mean's is 1/√f, a variance's √(2/f), a
        // covariance's 1/√f.
        let se = 1.0 / f.sqrt();
        for i in 0..steps {
            assert!((sum[i] / f).abs() < 4.5 * se, "mean at {i}: {}", sum[i] / f);
            assert!(
                (sq[i] / f - 1.0).abs() < 4.5 * 2f64.sqrt() * se,
                "variance at {i}: {}",
                sq[i] / f
            );
            for j in 0..steps {
                if i != j {
                    assert!(
                        (cross[i][j] / f).abs() < 4.5 * se,
                        "covariance of steps {i}, {j}: {}",
                        cross[i][j] / f
                    );
                }
            }
        }
    }

    #[test]
    fn past_the_last_block_the_noise_is_the_streams() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let inp = inputs(1, 2, &mut rng);
        let mut bridge = Bridge::default();
        let mut a = ChaCha8Rng::seed_from_u64(9);
        bridge.next(&inp, &mut a);
        bridge.next(&inp, &mut a);
        let mut b = a.clone();
        let free: [f64; CHANNELS] = std::array::from_fn(|_| StandardNormal.sample(&mut b));
        assert_eq!(bridge.next(&inp, &mut a), free);
    }
}
