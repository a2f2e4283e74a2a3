//! exp, ln, sin and cos written out in plain f64 arithmetic, for the diffusion sampler.
//!
//! The C library picks its own versions of these at load time by the CPU's features (glibc
//! has FMA builds of them), and they are not correctly rounded, so `f64::sin` may differ in
//! the last bit between two CPUs. The sampler's inputs (noise, time embedding, SiLU) come
//! from these instead: each is a fixed sequence of IEEE additions, multiplications and
//! divisions, which Rust neither reorders nor fuses, so it gives the same bits everywhere.
//! They are accurate to a few units in the last place over the ranges the sampler uses
//! (tested against the standard library).

/// ln 2 split for Cody–Waite reduction (0.693147180369…, 1.90821492927…e−10): `LN2_HI` has
/// its low 32 bits zero, so `k · LN2_HI` is exact for |k| < 2²⁰.
const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000);
const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76);

/// π/2 in three pieces (1.5707963267…, 6.0771005063…e−11, 2.0222662487…e−21; the first two
/// of 33 significant bits, so `k · piece` is exact for |k| < 2²⁰).
const PIO2_1: f64 = f64::from_bits(0x3ff9_21fb_5440_0000);
const PIO2_2: f64 = f64::from_bits(0x3dd0_b461_1a60_0000);
const PIO2_3: f64 = f64::from_bits(0x3ba3_198a_2e00_0000);

/// x rounded to the nearest integer, ties to even, for |x| < 2⁵¹: adding and taking away
/// 1.5 · 2⁵² leaves no fraction bits (the standard library's `round` is a call into the C
/// library on the baseline x86-64 target).
#[inline(always)]
fn round(x: f64) -> f64 {
    const MAGIC: f64 = 6_755_399_441_055_744.0;
    (x + MAGIC) - MAGIC
}

/// 2^k as an f64, for −1022 ≤ k ≤ 1023.
fn pow2(k: i64) -> f64 {
    debug_assert!((-1022..=1023).contains(&k));
    f64::from_bits(((k + 1023) as u64) << 52)
}

/// e^x.
pub fn exp(x: f64) -> f64 {
    if x.is_nan() {
        return x;
    }
    if x > 709.78 {
        return f64::INFINITY;
    }
    if x < -745.2 {
        return 0.0;
    }
    // x = k ln 2 + r, |r| ≤ ln 2 / 2.
    let k = round(x * std::f64::consts::LOG2_E);
    let r = (x - k * LN2_HI) - k * LN2_LO;
    // Taylor series to r¹³ (truncation below 10⁻¹⁷ for |r| ≤ 0.35), by Horner.
    const INV_FACT: [f64; 14] = [
        1.0,
        1.0,
        1.0 / 2.0,
        1.0 / 6.0,
        1.0 / 24.0,
        1.0 / 120.0,
        1.0 / 720.0,
        1.0 / 5040.0,
        1.0 / 40320.0,
        1.0 / 362880.0,
        1.0 / 3628800.0,
        1.0 / 39916800.0,
        1.0 / 479001600.0,
        1.0 / 6227020800.0,
    ];
    let mut p = INV_FACT[13];
    for c in INV_FACT[..13].iter().rev() {
        p = p * r + c;
    }
    let k = k as i64;
    if k > 1023 {
        p * pow2(k - 1) * 2.0
    } else if k < -1021 {
        p * pow2(k + 1000) * pow2(-1000)
    } else {
        p * pow2(k)
    }
}

/// The natural logarithm (NaN below 0, −∞ at 0).
pub fn ln(x: f64) -> f64 {
    if x.is_nan() || x < 0.0 {
        return f64::NAN;
    }
    if x == 0.0 {
        return f64::NEG_INFINITY;
    }
    if x.is_infinite() {
        return x;
    }
    let (mut x, mut e) = (x, 0i64);
    if x < f64::MIN_POSITIVE {
        x *= pow2(54);
        e -= 54;
    }
    let bits = x.to_bits();
    e += ((bits >> 52) & 0x7ff) as i64 - 1023;
    // m in [1, 2), then in (√½, √2].
    let mut m = f64::from_bits((bits & 0x000f_ffff_ffff_ffff) | (1023u64 << 52));
    if m > std::f64::consts::SQRT_2 {
        m *= 0.5;
        e += 1;
    }
    // ln m = 2 atanh(s), s = (m − 1)/(m + 1), |s| ≤ 0.172: the odd series to s²³.
    let f = m - 1.0;
    let s = f / (2.0 + f);
    let z = s * s;
    let mut p = 1.0 / 23.0;
    for n in (3..=21).rev().step_by(2) {
        p = p * z + 1.0 / n as f64;
    }
    let ln_m = 2.0 * s + 2.0 * s * (z * p);
    let e = e as f64;
    e * LN2_HI + (e * LN2_LO + ln_m)
}

/// x = k π/2 + r, |r| ≤ π/4 (accurate for |x| up to about 10⁶).
fn reduce(x: f64) -> (i64, f64) {
    let k = round(x * std::f64::consts::FRAC_2_PI);
    let r = ((x - k * PIO2_1) - k * PIO2_2) - k * PIO2_3;
    (k as i64, r)
}

/// sin r and cos r for |r| ≤ π/4 (Taylor series to r¹⁷ and r¹⁸).
fn sin_cos_kernel(r: f64) -> (f64, f64) {
    let z = r * r;
    let mut s = 1.0;
    let mut c = 1.0;
    // sin r = r (1 − z/(2·3) (1 − z/(4·5) (1 − …))), cos r = 1 − z/(1·2) (1 − z/(3·4) (…)).
    for n in (1..=8).rev() {
        let n = n as f64;
        s = 1.0 - z / ((2.0 * n) * (2.0 * n + 1.0)) * s;
        c = 1.0 - z / ((2.0 * n + 1.0) * (2.0 * n + 2.0)) * c;
    }
    (r * s, 1.0 - z / 2.0 * c)
}

/// sin x.
pub fn sin(x: f64) -> f64 {
    if !x.is_finite() {
        return f64::NAN;
    }
    let (k, r) = reduce(x);
    let (s, c) = sin_cos_kernel(r);
    match k.rem_euclid(4) {
        0 => s,
        1 => c,
        2 => -s,
        _ => -c,
    }
}

/// cos x.
pub fn cos(x: f64) -> f64 {
    if !x.is_finite() {
        return f64::NAN;
    }
    let (k, r) = reduce(x);
    let (s, c) = sin_cos_kernel(r);
    match k.rem_euclid(4) {
        0 => c,
        1 => -s,
        2 => -c,
        _ => s,
    }
}

/// The logistic function 1/(1 + e^−x), in f64, rounded to f32. SiLU calls it for every
/// activation, so e^−x has its own shorter series here (to r⁹: a relative error below
/// 10⁻¹¹, far under f32's 6 · 10⁻⁸).
#[inline]
pub fn sigmoid(x: f32) -> f32 {
    let y = -(x as f64);
    if !(-80.0..=80.0).contains(&y) {
        return (1.0 / (1.0 + exp(y))) as f32;
    }
    let k = round(y * std::f64::consts::LOG2_E);
    let r = (y - k * LN2_HI) - k * LN2_LO;
    let p = 1.0
        + r * (1.0
            + r * (1.0 / 2.0
                + r * (1.0 / 6.0
                    + r * (1.0 / 24.0
                        + r * (1.0 / 120.0
                            + r * (1.0 / 720.0
                                + r * (1.0 / 5040.0
                                    + r * (1.0 / 40320.0 + r * (1.0 / 362880.0)))))))));
    (1.0 / (1.0 + p * pow2(k as i64))) as f32
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Distance in units in the last place.
    fn ulps(a: f64, b: f64) -> u64 {
        let key = |v: f64| {
            let i = v.to_bits() as i64;
            if i < 0 {
                i64::MIN - i
            } else {
                i
            }
        };
        key(a).abs_diff(key(b))
    }

    fn grid(lo: f64, hi: f64, n: usize) -> impl Iterator<Item = f64> {
        (0..=n).map(move |i| lo + (hi - lo) * i as f64 / n as f64)
    }

    #[test]
    fn exp_and_ln_agree_with_the_standard_library_to_a_few_ulps() {
        let worst = grid(-700.0, 700.0, 200_001)
            .chain(grid(-1.0, 1.0, 100_001))
            .map(|x| ulps(exp(x), x.exp()))
            .max()
            .unwrap();
        assert!(worst <= 3, "exp: {worst} ulps");
        let worst = grid(-300.0, 300.0, 200_001)
            .map(|e| 10f64.powf(e / 10.0))
            .chain(grid(1e-300, 2.0, 100_001))
            .chain(grid(0.5, 1.5, 100_001))
            .map(|x| ulps(ln(x), x.ln()))
            .max()
            .unwrap();
        assert!(worst <= 3, "ln: {worst} ulps");
        assert_eq!(exp(0.0), 1.0);
        assert_eq!(ln(1.0), 0.0);
        assert_eq!(exp(-800.0), 0.0);
        assert_eq!(exp(800.0), f64::INFINITY);
        assert!(exp(-740.0) > 0.0 && (exp(-740.0) / (-740f64).exp() - 1.0).abs() < 1e-3);
        assert_eq!(ln(0.0), f64::NEG_INFINITY);
        assert!(ln(-1.0).is_nan());
        let tiny = f64::MIN_POSITIVE / 1024.0;
        assert!((ln(tiny) - tiny.ln()).abs() < 1e-12);
    }

    #[test]
    fn sin_and_cos_agree_with_the_standard_library() {
        // Relative to 1: near a zero the standard library's result is itself the rounding
        // of a tiny number, so absolute error is what counts.
        for x in grid(-1000.0, 1000.0, 400_001).chain(grid(-7.0, 7.0, 100_001)) {
            assert!((sin(x) - x.sin()).abs() <= 4e-16, "sin({x})");
            assert!((cos(x) - x.cos()).abs() <= 4e-16, "cos({x})");
        }
        for x in grid(-0.78, 0.78, 10_001) {
            assert!(ulps(sin(x), x.sin()) <= 2 || x == 0.0, "sin({x})");
            assert!(ulps(cos(x), x.cos()) <= 2, "cos({x})");
        }
        assert_eq!(sin(0.0), 0.0);
        assert_eq!(cos(0.0), 1.0);
        assert!(sin(f64::INFINITY).is_nan());
    }

    #[test]
    fn the_sigmoid_is_the_logistic_function() {
        let (mut exact, mut all) = (0, 0);
        for x in grid(-100.0, 100.0, 200_001) {
            let x = x as f32;
            let want = 1.0 / (1.0 + (-(x as f64)).exp());
            let got = sigmoid(x);
            // Within one f32 step of the true value, and its correct rounding nearly always.
            let step = (want as f32).max(f32::MIN_POSITIVE) as f64 * f32::EPSILON as f64;
            assert!(
                (got as f64 - want).abs() <= step,
                "{x}: {got} against {want}"
            );
            exact += usize::from(got == want as f32);
            all += 1;
        }
        assert!(
            exact as f64 >= 0.999 * all as f64,
            "{exact} of {all} correctly rounded"
        );
        assert_eq!(sigmoid(-1e6), 0.0);
        assert_eq!(sigmoid(1e6), 1.0);
    }

    /// The bits of a few values, fixed here: another CPU or compiler that computed any of
    /// them differently fails this test.
    #[test]
    fn the_bits_are_the_committed_ones() {
        let values = [
            exp(1.0),
            exp(-3.25),
            ln(2.5),
            ln(1e-7),
            sin(3.0),
            cos(700.25),
            sigmoid(0.3) as f64,
            sigmoid(-7.5) as f64,
        ];
        let bits: Vec<u64> = values.iter().map(|v| v.to_bits()).collect();
        assert_eq!(bits, BITS, "{bits:#x?}");
    }
    const BITS: [u64; 8] = [
        0x4005_bf0a_8b14_576a,
        0x3fa3_da36_8521_902d,
        0x3fed_5240_f0e0_e078,
        0xc030_1e3b_843e_aa73,
        0x3fc2_1038_6db6_d55b,
        0xbfee_52bb_4696_a584,
        0x3fe2_61d5_4000_0000,
        0x3f42_1d0b_2000_0000,
    ];
}
