//! Counting a control cycle's operations, to check what a law declares in
//! [`crate::ControlLaw::ops`].
//!
//! [`Counted`] is an `f64` that counts every addition, subtraction, multiplication, division
//! and negation made with it (on this thread), and a sine or cosine as [`TRIG`], the charge
//! the dynamics crate's counts use. Comparisons are free. Write a law's arithmetic once, generic over
//! [`Real`]; run it on `f64` in the law and on [`Counted`] in a test, and compare the count
//! with the declaration:
//!
//! ```
//! use xpdcs_control::ops::{self, Counted, Real};
//!
//! /// tau = -kp e - kd e', per joint.
//! fn feedback<S: Real>(kp: &[S], kd: &[S], e: &[S], de: &[S], tau: &mut [S]) {
//!     for i in 0..tau.len() {
//!         tau[i] = -(kp[i] * e[i] + kd[i] * de[i]);
//!     }
//! }
//!
//! let v = |x: f64| vec![Counted::from(x); 2];
//! let mut tau = v(0.0);
//! let counted = ops::count(|| feedback(&v(1.0), &v(2.0), &v(0.1), &v(0.2), &mut tau));
//! assert_eq!(counted, 8); // per joint: two products, a sum and a negation
//! ```

use std::cell::Cell;
use std::ops::{Add, AddAssign, Div, DivAssign, Mul, MulAssign, Neg, Sub, SubAssign};

thread_local! {
    static OPERATIONS: Cell<u64> = const { Cell::new(0) };
}

/// Operations charged for a sine or a cosine (`xpdcs_dynamics::cost::TRIG`): a polynomial
/// routine on a machine without transcendental instructions, as the T800.
pub const TRIG: u64 = xpdcs_dynamics::cost::TRIG;

fn tally_n(n: u64) {
    OPERATIONS.with(|c| c.set(c.get() + n));
}

fn tally() {
    tally_n(1);
}

/// The operations [`Counted`] values made on this thread while `f` ran.
pub fn count(f: impl FnOnce()) -> u64 {
    let before = OPERATIONS.with(Cell::get);
    f();
    OPERATIONS.with(Cell::get) - before
}

/// The scalar a law's arithmetic is written over: `f64` in a run, [`Counted`] in a check.
pub trait Real:
    Copy
    + PartialOrd
    + From<f64>
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
    + DivAssign
{
    /// The value as an `f64` (free: no operation).
    fn value(self) -> f64;

    /// Sine and cosine (two trigonometric evaluations).
    fn sin_cos(self) -> (Self, Self);
}

impl Real for f64 {
    #[inline(always)]
    fn value(self) -> f64 {
        self
    }

    #[inline(always)]
    fn sin_cos(self) -> (f64, f64) {
        f64::sin_cos(self)
    }
}

/// An `f64` that counts its arithmetic operations (see [`count`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, PartialOrd)]
pub struct Counted(pub f64);

impl From<f64> for Counted {
    fn from(v: f64) -> Self {
        Counted(v)
    }
}

impl Real for Counted {
    fn value(self) -> f64 {
        self.0
    }

    fn sin_cos(self) -> (Counted, Counted) {
        tally_n(2 * TRIG);
        let (s, c) = self.0.sin_cos();
        (Counted(s), Counted(c))
    }
}

macro_rules! counted_binary {
    ($trait:ident, $method:ident, $assign:ident, $assign_method:ident, $op:tt) => {
        impl $trait for Counted {
            type Output = Counted;
            fn $method(self, other: Counted) -> Counted {
                tally();
                Counted(self.0 $op other.0)
            }
        }
        impl $assign for Counted {
            fn $assign_method(&mut self, other: Counted) {
                tally();
                self.0 = self.0 $op other.0;
            }
        }
    };
}

counted_binary!(Add, add, AddAssign, add_assign, +);
counted_binary!(Sub, sub, SubAssign, sub_assign, -);
counted_binary!(Mul, mul, MulAssign, mul_assign, *);
counted_binary!(Div, div, DivAssign, div_assign, /);

impl Neg for Counted {
    type Output = Counted;
    fn neg(self) -> Counted {
        tally();
        Counted(-self.0)
    }
}
