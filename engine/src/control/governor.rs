//! The altitude-rate governor (`[safety] altitude_rate_governor`, ours; not
//! in the paper): the altitude reference eq. 36 is given, moved toward the
//! vehicle just enough that the loop asks for no vertical rate beyond a
//! fraction of the barriers' climb and descent limits (docs/design-choices.md
//! §7, "Vertical rates first, and the altitude-rate governor").
//!
//! A reference governor in the sense of E. Garone, S. Di Cairano,
//! I. Kolmanovsky, "Reference and command governors for systems with
//! constraints: a survey on theory and applications", Automatica 75, 2017:
//! the command is shaped so that the loop's own response respects the
//! constraint, and the safety filter is left with what the governor cannot
//! foresee.

/// The altitude reference (z_g, ż_g, z̈_g) eq. 36 is given under
/// [`crate::control::safety::SafetyConfig::altitude_rate_governor`] (NED, z down). Eq. 30's surface
/// s = ė + λe with e = z − z_g is s = ż − ż*, ż* = ż_g − λ(z − z_g): the
/// loop drives the vertical rate to ż*. The paper's ż* = ż_ref − λ(z − z_ref)
/// is kept while it lies within [−climb, descent]; otherwise ż* is clamped
/// there, ż_g = ż_ref clamped likewise and z_g placed so that
/// ż_g − λ(z − z_g) = ż*, with no feed-forward z̈ (the rate is being held).
/// Both clamps are continuous, so z_g and ż_g are continuous in the state
/// and the inner loop's filtered errors (eqs. 31, 33) see no jump when the
/// governor engages (only the feed-forward z̈_ref, at most the trajectory's
/// ≈ 0.5 m/s², steps to 0).
pub fn governed_altitude_reference(
    z: f64,
    reference: [f64; 3],
    lambda: f64,
    climb_m_s: f64,
    descent_m_s: f64,
) -> [f64; 3] {
    let [z_ref, z_ref_dot, _] = reference;
    let wanted = z_ref_dot - lambda * (z - z_ref);
    let within = |v: f64| (-climb_m_s..=descent_m_s).contains(&v);
    if within(wanted) && within(z_ref_dot) {
        return reference;
    }
    let held = wanted.clamp(-climb_m_s, descent_m_s);
    let z_g_dot = z_ref_dot.clamp(-climb_m_s, descent_m_s);
    [z - (z_g_dot - held) / lambda, z_g_dot, 0.0]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The governor by hand (λ = 1, climb 3, descent 2; NED, z down).
    #[test]
    fn the_altitude_governor_limits_the_asked_rate_and_is_continuous() {
        let gov = |z: f64, r: [f64; 3]| governed_altitude_reference(z, r, 1.0, 3.0, 2.0);
        // Near the path the reference is untouched, bit for bit.
        let r = [-100.0, 0.5, 0.2];
        // ż* = 0.5 + 1 = 1.5 ≤ 2.
        assert_eq!(gov(-101.0, r), r);
        // 33 m above the path: the paper's loop asks ż* = 0 + 33 m/s; the
        // governor asks the descent limit, 2 m/s: z_g = z − (0 − 2)/1.
        let [z_g, z_g_dot, z_g_ddot] = gov(-133.0, [-100.0, 0.0, 0.4]);
        assert_eq!((z_g, z_g_dot, z_g_ddot), (-131.0, 0.0, 0.0));
        // 10 m below while the path climbs at 1 m/s: ż* = −1 − 10 = −11,
        // held at −3: z_g = z − (−1 + 3) = z − 2.
        assert_eq!(gov(-90.0, [-100.0, -1.0, 0.0]), [-92.0, -1.0, 0.0]);
        // The path itself descends faster than the limit (2.5 > 2) and the
        // vehicle is on it: ż_g = 2, ż* = 2, z_g = z.
        assert_eq!(gov(-50.0, [-50.0, 2.5, 0.0]), [-50.0, 2.0, 0.0]);
        // Continuity where the clamp engages: ż* = 2 exactly at z = −101.5
        // with the reference of the first case.
        let edge = -101.5;
        for dz in [-1e-9, 1e-9] {
            let [z_g, z_g_dot, _] = gov(edge + dz, r);
            assert!((z_g - r[0]).abs() < 1e-8 && (z_g_dot - r[1]).abs() < 1e-12);
        }
        // Eq. 30's surface from the governed reference asks for ż* exactly.
        for z in [-140.0, -101.0, -95.0, -60.0] {
            for r in [[-100.0, 0.0, 0.0], [-100.0, 2.6, 0.0], [-100.0, -3.4, 0.0]] {
                let [z_g, z_g_dot, _] = gov(z, r);
                let asked = z_g_dot - (z - z_g);
                let paper = r[1] - (z - r[0]);
                assert!((asked - paper.clamp(-3.0, 2.0)).abs() < 1e-12, "{z} {r:?}");
            }
        }
    }
}
