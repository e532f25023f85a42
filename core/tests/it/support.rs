//! Helpers shared by the integration tests.

use gtpfa::math::Quat;

/// A small deterministic generator (SplitMix64), so tests need no RNG crate.
pub struct Rng(pub u64);

impl Rng {
    /// The next 64 random bits.
    pub fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1) with 24 bits.
    pub fn unit(&mut self) -> f32 {
        (self.next() >> 40) as f32 / (1u64 << 24) as f32
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.unit()
    }

    /// A random rotation, cheaply: four uniform components, normalised (not uniform over
    /// rotations; the `+ 0.01` keeps it away from the zero quaternion).
    pub fn rough_quat(&mut self) -> Quat {
        Quat::from_xyzw(
            self.range(-1.0, 1.0),
            self.range(-1.0, 1.0),
            self.range(-1.0, 1.0),
            self.range(-1.0, 1.0) + 0.01,
        )
        .normalize()
    }

    /// A uniformly random rotation (rejection sampling in the unit 4-ball).
    pub fn quat(&mut self) -> Quat {
        loop {
            let v = [self.range(-1.0, 1.0), self.range(-1.0, 1.0), self.range(-1.0, 1.0), self.range(-1.0, 1.0)];
            let n2: f32 = v.iter().map(|x| x * x).sum();
            if n2 > 0.01 && n2 <= 1.0 {
                return Quat::from_xyzw(v[0], v[1], v[2], v[3]).normalize();
            }
        }
    }
}
