//! xpdcs-dynamics behind a C ABI for `pair.cpp`. Each batch call runs one algorithm over
//! `count` states laid out one after another, so that neither side pays a call per state
//! across the language boundary, and returns a checksum of the results so that neither
//! side's work can be optimised away.

use std::ffi::{CStr, c_char};

use xpdcs_dynamics::nalgebra::DMatrix;
use xpdcs_dynamics::{Gravity, Robot, Workspace};

pub struct Pair {
    robot: Robot,
    ws: Workspace,
    m: DMatrix<f64>,
    out: Vec<f64>,
}

/// Loads a URDF; null (after printing why) if it does not load.
///
/// # Safety
/// `path` is a NUL-terminated string.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn xpdcs_load(path: *const c_char) -> *mut Pair {
    let path = unsafe { CStr::from_ptr(path) }.to_string_lossy().into_owned();
    match Robot::from_urdf_file(&path) {
        Ok(robot) => {
            let n = robot.dof();
            let ws = robot.workspace();
            Box::into_raw(Box::new(Pair {
                robot,
                ws,
                m: DMatrix::zeros(n, n),
                out: vec![0.0; n],
            }))
        }
        Err(e) => {
            eprintln!("{e}");
            std::ptr::null_mut()
        }
    }
}

/// # Safety
/// `pair` comes from [`xpdcs_load`].
#[unsafe(no_mangle)]
pub unsafe extern "C" fn xpdcs_dof(pair: *const Pair) -> usize {
    unsafe { &*pair }.robot.dof()
}

/// The mass matrix at `q` (n values), column-major into `m` (n x n).
///
/// # Safety
/// `pair` comes from [`xpdcs_load`]; `q` holds n values and `m` room for n * n.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn xpdcs_mass_matrix(pair: *mut Pair, q: *const f64, m: *mut f64) {
    let pair = unsafe { &mut *pair };
    let n = pair.robot.dof();
    let q = unsafe { std::slice::from_raw_parts(q, n) };
    pair.robot.mass_matrix(&mut pair.ws, q, &mut pair.m);
    unsafe { std::slice::from_raw_parts_mut(m, n * n) }.copy_from_slice(pair.m.as_slice());
}

/// Which algorithm a batch runs.
#[repr(C)]
#[derive(Clone, Copy)]
pub enum Algorithm {
    Crba = 0,
    Rnea = 1,
    Aba = 2,
}

/// Runs `algorithm` on `count` states (`q`, `qd` and `u` hold n values per state; `u` is
/// qdd for RNEA and tau for ABA, unused by CRBA) and returns the sum of M(0, 0) or of the
/// first output.
///
/// # Safety
/// `pair` comes from [`xpdcs_load`]; each array holds `count * n` values.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn xpdcs_batch(
    pair: *mut Pair,
    algorithm: Algorithm,
    count: usize,
    q: *const f64,
    qd: *const f64,
    u: *const f64,
) -> f64 {
    let pair = unsafe { &mut *pair };
    let n = pair.robot.dof();
    let (q, qd, u) = unsafe {
        (
            std::slice::from_raw_parts(q, count * n),
            std::slice::from_raw_parts(qd, count * n),
            std::slice::from_raw_parts(u, count * n),
        )
    };
    let mut checksum = 0.0;
    for k in 0..count {
        let s = k * n..(k + 1) * n;
        let (q, qd, u) = (&q[s.clone()], &qd[s.clone()], &u[s]);
        match algorithm {
            Algorithm::Crba => {
                pair.robot.mass_matrix(&mut pair.ws, q, &mut pair.m);
                checksum += pair.m[(0, 0)];
            }
            Algorithm::Rnea => {
                pair.robot
                    .rnea(&mut pair.ws, q, qd, u, Gravity::On, &mut pair.out);
                checksum += pair.out[0];
            }
            Algorithm::Aba => {
                pair.robot
                    .forward_dynamics(&mut pair.ws, q, qd, u, Gravity::On, &mut pair.out);
                checksum += pair.out[0];
            }
        }
    }
    checksum
}

/// The robot's gravity vector, into `g` (3 values).
///
/// # Safety
/// `pair` comes from [`xpdcs_load`]; `g` has room for 3 values.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn xpdcs_gravity(pair: *const Pair, g: *mut f64) {
    let gravity = unsafe { &*pair }.robot.gravity;
    unsafe { std::slice::from_raw_parts_mut(g, 3) }.copy_from_slice(gravity.as_slice());
}
