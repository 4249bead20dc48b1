//! The little float math that `core` lacks (no `libm` needed).

/// Square root by Newton's iteration from a bit-level first guess; 0 for
/// NaN, zero and negative inputs, `x` itself for +inf. Relative error below
/// 1e-6 over the normal range, which is all the fraction arithmetic needs.
pub(crate) fn sqrt(x: f32) -> f32 {
    if !(x > 0.0) {
        return 0.0;
    }
    if !x.is_finite() {
        return x;
    }
    // Halving the exponent bits gives a guess within a factor of 2.
    let mut y = f32::from_bits((x.to_bits() >> 1).wrapping_add(0x1fbd_1df5));
    for _ in 0..5 {
        y = 0.5 * (y + x / y);
    }
    y
}

#[cfg(test)]
mod tests {
    use super::sqrt;

    #[test]
    fn matches_std() {
        for &x in &[1e-30f32, 1e-6, 0.01, 0.25, 0.5, 0.81, 1.0, 2.0, 1e6, 3e38] {
            let err = (sqrt(x) - x.sqrt()).abs() / x.sqrt();
            assert!(err < 1e-6, "sqrt({x}) = {} vs {}", sqrt(x), x.sqrt());
        }
        assert_eq!(sqrt(f32::NAN), 0.0);
        assert_eq!(sqrt(-1.0), 0.0);
        assert_eq!(sqrt(f32::INFINITY), f32::INFINITY);
    }
}
