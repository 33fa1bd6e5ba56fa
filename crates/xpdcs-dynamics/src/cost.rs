//! Floating-point operation counts of the algorithms as implemented here, for the transputer
//! compute-time model (a T800 at 20 MHz sustains about 1.5 Mflop/s).
//!
//! Counted by hand from `spatial.rs` and `algorithms.rs`: a 3x3 matrix-vector product is 15
//! flops, a cross product 9, a Plücker motion or force transform 42, a rigid-body
//! inertia-times-motion 42. A sine or cosine is charged [`TRIG`] flops, the cost of a
//! polynomial library routine on a machine without transcendental instructions.

/// Flops charged per sine or cosine.
pub const TRIG: u64 = 20;

/// Joint transform at q: Rodrigues (50 + sin and cos) and the product with the origin (45).
const TRANSFORM_PER_BODY: u64 = 95 + 2 * TRIG;
/// Forward pass: two motion transforms (84), the velocity-product term (30), adds (30).
const FORWARD_PER_BODY: u64 = 144;
/// Body force I a + v x* I v: two inertia products (84), a force cross product (30), add (6).
const BODY_FORCE: u64 = 120;
/// Backward pass: projection on the axis (11), force transform (42), add (6).
const BACKWARD_PER_BODY: u64 = 59;

/// RNEA (and the bias and gravity variants) for `dof` bodies.
pub fn rnea(dof: usize) -> u64 {
    dof as u64 * (TRANSFORM_PER_BODY + FORWARD_PER_BODY + BODY_FORCE + BACKWARD_PER_BODY)
}

/// The regressor: forward pass, ten unit body forces per body, and each column carried to
/// every joint below it (projection and force transform per pair).
pub fn regressor(dof: usize) -> u64 {
    let n = dof as u64;
    let pairs = n * (n + 1) / 2;
    n * (TRANSFORM_PER_BODY + FORWARD_PER_BODY + 10 * BODY_FORCE) + pairs * 10 * (11 + 42)
}
