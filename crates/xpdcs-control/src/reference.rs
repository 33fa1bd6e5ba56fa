//! Reference trajectories with analytic position, velocity and acceleration.
//!
//! The paper's references (eq. 9-10 and 14-15) are sums of sinusoids per joint; point-to-point
//! moves are quintic polynomials. Joints are given by name in configs and resolved to chain
//! indices once, so sampling at the control rate is a loop over a fixed array.

/// Eq. 14's ratio of link 0's frequency to link 1's.
pub const PAPER_FIG5_ALPHA: f64 = 0.789;

/// One term `amplitude * sin(omega * t + phase)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sine {
    pub amplitude: f64,
    /// Angular frequency, rad/s.
    pub omega: f64,
    pub phase: f64,
}

/// A rest-to-rest quintic move from `from` to `to` during [start, start + duration].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quintic {
    pub from: f64,
    pub to: f64,
    pub start: f64,
    pub duration: f64,
}

/// The reference of one joint.
#[derive(Debug, Clone, PartialEq)]
pub enum JointReference {
    /// `offset + sum of sines`.
    Sines {
        offset: f64,
        terms: Vec<Sine>,
    },
    Quintic(Quintic),
}

/// Desired position, velocity and acceleration of one joint at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Setpoint {
    pub position: f64,
    pub velocity: f64,
    pub acceleration: f64,
}

impl JointReference {
    pub fn constant(value: f64) -> Self {
        JointReference::Sines {
            offset: value,
            terms: Vec::new(),
        }
    }

    pub fn sine(amplitude: f64, omega: f64) -> Self {
        JointReference::Sines {
            offset: 0.0,
            terms: vec![Sine {
                amplitude,
                omega,
                phase: 0.0,
            }],
        }
    }

    pub fn at(&self, t: f64) -> Setpoint {
        match self {
            JointReference::Sines { offset, terms } => {
                let mut out = Setpoint {
                    position: *offset,
                    ..Setpoint::default()
                };
                for s in terms {
                    let (sin, cos) = (s.omega * t + s.phase).sin_cos();
                    out.position += s.amplitude * sin;
                    out.velocity += s.amplitude * s.omega * cos;
                    out.acceleration -= s.amplitude * s.omega * s.omega * sin;
                }
                out
            }
            JointReference::Quintic(m) => {
                let tau = ((t - m.start) / m.duration).clamp(0.0, 1.0);
                let moving = t > m.start && t < m.start + m.duration;
                let span = m.to - m.from;
                // s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5: zero velocity and acceleration at
                // both ends.
                let (t2, t3) = (tau * tau, tau * tau * tau);
                let s = t3 * (10.0 - 15.0 * tau + 6.0 * t2);
                let ds = 30.0 * t2 * (1.0 - 2.0 * tau + t2);
                let dds = 60.0 * tau * (1.0 - 3.0 * tau + 2.0 * t2);
                Setpoint {
                    position: m.from + span * s,
                    velocity: if moving { span * ds / m.duration } else { 0.0 },
                    acceleration: if moving {
                        span * dds / (m.duration * m.duration)
                    } else {
                        0.0
                    },
                }
            }
        }
    }
}

/// A reference for every joint of a robot, in chain order.
#[derive(Debug, Clone, PartialEq)]
pub struct Reference {
    pub joints: Vec<JointReference>,
}

/// The paper's joint labels: "link 0" is the elbow and "link 1" the shoulder.
#[derive(Debug, Clone, Copy)]
pub struct PaperJoints {
    /// Chain index of the paper's link 0 (the geared elbow).
    pub link0: usize,
    /// Chain index of the paper's link 1 (the direct-drive shoulder).
    pub link1: usize,
}

impl Reference {
    /// Figure 4, eq. 9-10: q_d0 = 0, q_d1 = 1.0 sin(pi t).
    pub fn paper_fig4(dof: usize, joints: PaperJoints) -> Self {
        let mut r = Reference::hold(dof);
        r.joints[joints.link0] = JointReference::constant(0.0);
        r.joints[joints.link1] = JointReference::sine(1.0, std::f64::consts::PI);
        r
    }

    /// Figures 5-6, eq. 14-15: q_d0 = 0.125 sin(alpha omega t), q_d1 = 0.25 sin(omega t),
    /// with the paper's alpha = [`PAPER_FIG5_ALPHA`].
    pub fn paper_fig5(dof: usize, joints: PaperJoints, omega: f64) -> Self {
        const ALPHA: f64 = PAPER_FIG5_ALPHA;
        let mut r = Reference::hold(dof);
        r.joints[joints.link0] = JointReference::sine(0.125, ALPHA * omega);
        r.joints[joints.link1] = JointReference::sine(0.25, omega);
        r
    }

    /// Every joint held at zero.
    pub fn hold(dof: usize) -> Self {
        Reference {
            joints: vec![JointReference::constant(0.0); dof],
        }
    }

    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    /// Fill `out` (one per joint) at time `t`.
    pub fn sample(&self, t: f64, out: &mut [Setpoint]) {
        for (o, j) in out.iter_mut().zip(&self.joints) {
            *o = j.at(t);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Velocity and acceleration are the derivatives of position (central differences).
    #[test]
    fn derivatives_are_consistent() {
        let refs = [
            JointReference::Sines {
                offset: 0.2,
                terms: vec![
                    Sine {
                        amplitude: 0.3,
                        omega: 2.0,
                        phase: 0.1,
                    },
                    Sine {
                        amplitude: -0.1,
                        omega: 7.0,
                        phase: 1.0,
                    },
                ],
            },
            JointReference::Quintic(Quintic {
                from: -0.5,
                to: 1.0,
                start: 0.5,
                duration: 2.0,
            }),
        ];
        let h = 1e-5;
        for r in &refs {
            for k in 0..300 {
                let t = 0.01 * k as f64;
                let (a, b, c) = (r.at(t - h), r.at(t), r.at(t + h));
                assert!(((c.position - a.position) / (2.0 * h) - b.velocity).abs() < 1e-6);
                assert!(((c.velocity - a.velocity) / (2.0 * h) - b.acceleration).abs() < 1e-4);
            }
        }
    }

    #[test]
    fn quintic_rests_at_both_ends() {
        let m = JointReference::Quintic(Quintic {
            from: 1.0,
            to: 3.0,
            start: 1.0,
            duration: 2.0,
        });
        assert_eq!(
            m.at(0.0),
            Setpoint {
                position: 1.0,
                velocity: 0.0,
                acceleration: 0.0
            }
        );
        assert_eq!(
            m.at(5.0),
            Setpoint {
                position: 3.0,
                velocity: 0.0,
                acceleration: 0.0
            }
        );
        assert!((m.at(2.0).position - 2.0).abs() < 1e-15);
    }

    #[test]
    fn paper_references_follow_the_paper_labels() {
        // Chain order shoulder, elbow: the paper's link 0 (elbow) is index 1.
        let joints = PaperJoints { link0: 1, link1: 0 };
        let fig4 = Reference::paper_fig4(2, joints);
        assert_eq!(fig4.joints[1].at(0.3).position, 0.0);
        assert!((fig4.joints[0].at(0.5).position - 1.0).abs() < 1e-15);
        let fig5 = Reference::paper_fig5(2, joints, 8.0);
        let t = 0.1;
        assert!((fig5.joints[1].at(t).position - 0.125 * (0.789 * 8.0 * t).sin()).abs() < 1e-15);
        assert!((fig5.joints[0].at(t).position - 0.25 * (8.0 * t).sin()).abs() < 1e-15);
    }
}
