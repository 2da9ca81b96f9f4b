//! Counter-based random streams: every random number the estimators draw
//! comes from a ChaCha20 generator keyed by (seed, domain, a, b), so a point
//! is reproducible from its coordinates alone, independently of the order in
//! which batches are evaluated, of the thread count, and of a restart.

use rand_chacha::rand_core::SeedableRng;
use rand_chacha::ChaCha20Rng;

/// The purpose of a stream; part of the key so that two estimators (or two
/// uses inside one) never share numbers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub(crate) enum Domain {
    /// Subset simulation: (level, chain, step).
    Subset = 1,
    /// Importance sampling: (stage, index).
    Importance = 2,
    /// Subset simulation's stream seeds: (level, chain, step), the same
    /// coordinates as [`Domain::Subset`] in a separate stream, so that
    /// drawing the stream seeds leaves the u sequences untouched.
    SubsetStream = 3,
    /// Importance sampling's stream seeds: (stage, index), separate from
    /// [`Domain::Importance`] for the same reason.
    ImportanceStream = 4,
    /// The cross-entropy update's own draws (a Gaussian mixture's k-means++
    /// start): (stage, 0).
    ImportanceFit = 5,
}

/// A generator for (seed, domain, major, a, b). The 256-bit ChaCha key is the
/// concatenation of the four words, so distinct coordinates give distinct,
/// independent streams (no hashing, no collisions).
pub(crate) fn stream(seed: u64, domain: Domain, major: u32, a: u64, b: u64) -> ChaCha20Rng {
    let mut key = [0u8; 32];
    key[0..8].copy_from_slice(&seed.to_le_bytes());
    let tag = ((domain as u64) << 32) | u64::from(major);
    key[8..16].copy_from_slice(&tag.to_le_bytes());
    key[16..24].copy_from_slice(&a.to_le_bytes());
    key[24..32].copy_from_slice(&b.to_le_bytes());
    ChaCha20Rng::from_seed(key)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    #[test]
    fn streams_differ_by_each_coordinate_and_repeat_exactly() {
        let draw = |s, d, m, a, b| stream(s, d, m, a, b).gen::<u64>();
        let base = draw(7, Domain::Subset, 1, 2, 3);
        assert_eq!(base, draw(7, Domain::Subset, 1, 2, 3));
        assert_ne!(base, draw(8, Domain::Subset, 1, 2, 3));
        assert_ne!(base, draw(7, Domain::Importance, 1, 2, 3));
        assert_ne!(base, draw(7, Domain::SubsetStream, 1, 2, 3));
        assert_ne!(
            draw(7, Domain::Importance, 1, 2, 3),
            draw(7, Domain::ImportanceStream, 1, 2, 3)
        );
        assert_ne!(base, draw(7, Domain::Subset, 2, 2, 3));
        assert_ne!(base, draw(7, Domain::Subset, 1, 3, 3));
        assert_ne!(base, draw(7, Domain::Subset, 1, 2, 4));
    }
}
