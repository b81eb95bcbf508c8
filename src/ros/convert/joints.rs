//! Joint states in and out, matched by name.

use super::*;

/// Why a joint state was refused.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum JointStateRejection {
    /// `position` and `name` differ in length.
    #[error("joint state has {names} names but {positions} positions")]
    LengthMismatch {
        /// `name.len()`.
        names: usize,
        /// `position.len()`.
        positions: usize,
    },
    /// A configured joint is not in the message.
    #[error("joint state lacks joint '{0}'")]
    MissingJoint(String),
    /// A position of a configured joint is NaN or infinite.
    #[error("joint state position of '{0}' is not finite")]
    NonFinite(String),
}

/// Matches `sensor_msgs/JointState` names to the robot's A1..A7 order. Other
/// joints in the message are ignored; order does not matter.
#[derive(Clone, Debug)]
pub struct JointMatcher {
    names: [String; 7],
}

impl JointMatcher {
    /// For the robot's joint names A1..A7.
    pub fn new(names: &[String; 7]) -> Self {
        JointMatcher {
            names: names.clone(),
        }
    }

    /// The positions \[rad\] of the 7 joints in A1..A7 order, and the
    /// velocities if the message carries them for every joint.
    pub fn positions(
        &self,
        msg: &JointState,
    ) -> Result<(Joints, Option<Joints>), JointStateRejection> {
        if msg.position.len() != msg.name.len() {
            return Err(JointStateRejection::LengthMismatch {
                names: msg.name.len(),
                positions: msg.position.len(),
            });
        }
        let has_vel = msg.velocity.len() == msg.name.len();
        let mut q = Joints::zeros();
        let mut v = Joints::zeros();
        for (i, want) in self.names.iter().enumerate() {
            let k = msg
                .name
                .iter()
                .position(|n| n == want)
                .ok_or_else(|| JointStateRejection::MissingJoint(want.clone()))?;
            let x = msg.position[k];
            if !x.is_finite() {
                return Err(JointStateRejection::NonFinite(want.clone()));
            }
            q[i] = x;
            if has_vel {
                v[i] = msg.velocity[k];
            }
        }
        let vel = (has_vel && v.iter().all(|x| x.is_finite())).then_some(v);
        Ok((q, vel))
    }
}

/// A `sensor_msgs/JointState` with names, positions \[rad\] and velocities \[rad/s\].
pub fn joint_state(names: &[String; 7], q: &[f64; 7], v: &[f64; 7]) -> JointState {
    JointState {
        header: header_now(""),
        name: names.to_vec(),
        position: q.to_vec(),
        velocity: v.to_vec(),
        effort: Vec::new(),
    }
}
