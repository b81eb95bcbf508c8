//! A robot from its URDF: `robot: "urdf:PATH"` → [`RobotModel`].
//!
//! # Selecting the chain
//! `urdf:PATH` takes the chain from the URDF's root link to the end of its
//! single chain of seven revolute joints; `urdf:PATH#base=LINK,tip=LINK`
//! names either end (both keys optional, in any order). The tip defaults to
//! the last link reached from the seventh revolute joint through fixed joints
//! only (e.g. `lbr_link_ee`); where fixed joints branch there, to the link
//! where they branch. No other movable joint may lie between base and tip.
//!
//! `robot_description[#base=LINK,tip=LINK]` ([`DESCRIPTION_SOURCE`]) selects
//! the same way in the URDF that `armangle_node` receives on its
//! `robot_description` topic (as `robot_state_publisher` serves it).
//!
//! # What is checked
//! The chain must be an S-R-S arm in the closed-form convention, which is
//! checked on the joint **axes** as lines, not on the joint-frame origins
//! (the KUKA descriptions carry lateral offsets along the joint axes that
//! cancel): in the zero configuration and in a few others, the axes of
//! joints 1–3 meet in one point (the shoulder), those of joints 5–7 in
//! another (the wrist), and joint 4's axis meets the shoulder–elbow line
//! (joint 3's axis) and the elbow–wrist line (joint 5's axis). At zero the
//! axes must lie as the convention has them (A1 the base z axis through the
//! base origin; A2 ±y, A3 ±z, A4 ±y, A5 ±z, A6 ±y, A7 ±z, the arm stretched
//! up) and the tip on the A7 axis. Last, the tip pose of the URDF chain is
//! compared with the model's forward kinematics on pseudo-random
//! configurations. A chain that fails is refused with the joint and the
//! offset found \[m\].
//!
//! # What is derived
//! d_BS, d_SE, d_EW from the axis intersections; d_WF up to the tip link's
//! origin, the tool rotation from the tip link's orientation (tool length 0);
//! joint names, the base frame (the base link); position limits (symmetric:
//! the smaller of |lower| and upper; continuous or wider than ±π means ±π,
//! "no limit") and velocity limits from `<limit>`. Acceleration and jerk
//! limits: URDF 1.2's `acceleration` / `jerk` where given, else the matching
//! shipped preset's when position and velocity limits equal one of them,
//! else 5 × velocity and 20 × acceleration as for a preset without them.
//! A joint that turns about the opposite axis to the convention's (the LWR
//! descriptions' A2, A4, A6) gets a sign of −1 in
//! [`RobotModel::joint_signs`].

use super::robot::{RobotConfig, RobotConfigError, BUILTIN_PRESETS};
use crate::kinematics::reference::chain;
use crate::kinematics::robot::{
    JointLimits, RobotModel, Tool, DEFAULT_ACCEL_PER_VEL, DEFAULT_JERK_PER_ACCEL,
};
use crate::kinematics::Joints;
use core::f64::consts::PI;
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, Unit, UnitQuaternion, Vector3};
use std::collections::HashMap;
use std::path::Path;

/// Prefix of a robot given as a URDF file.
pub const URDF_PREFIX: &str = "urdf:";

/// Largest accepted offset between joint axes that should meet \[m\].
pub const AXIS_OFFSET_TOL_M: f64 = 1e-6;
/// Largest accepted angle between an axis and the convention's direction \[rad\].
pub const AXIS_ANGLE_TOL_RAD: f64 = 1e-6;

/// One revolute joint of the chain: the fixed transform from the previous
/// joint's child frame (or the base) to this joint's frame, and its axis.
#[derive(Clone, Debug)]
struct Segment {
    name: String,
    /// Base-side transform up to this joint's frame (fixed joints included).
    t_prev_joint: Isometry3<f64>,
    axis: Unit<Vector3<f64>>,
    limit: urdf_rs::JointLimit,
    continuous: bool,
}

/// The seven revolute joints between a base and a tip link of a URDF, with
/// their fixed transforms: forward kinematics in the URDF's own convention.
#[derive(Clone, Debug)]
pub struct UrdfChain {
    /// Robot name in the URDF.
    pub robot_name: String,
    /// Base link.
    pub base_link: String,
    /// Tip link.
    pub tip_link: String,
    segments: Vec<Segment>,
    t_joint7_tip: Isometry3<f64>,
}

/// A joint axis as a line in the base frame.
#[derive(Clone, Copy, Debug)]
struct Line {
    p: Vector3<f64>,
    d: Vector3<f64>,
}

impl UrdfChain {
    /// Joint names A1..A7.
    pub fn joint_names(&self) -> [String; 7] {
        core::array::from_fn(|i| self.segments[i].name.clone())
    }

    /// Tip pose in the base frame for joint values `q` in the URDF's
    /// convention, and each joint's axis (a point on it, its direction).
    fn frames(&self, q: &Joints) -> (Isometry3<f64>, [Line; 7]) {
        let mut t = Isometry3::identity();
        let mut lines = [Line {
            p: Vector3::zeros(),
            d: Vector3::z(),
        }; 7];
        for (i, s) in self.segments.iter().enumerate() {
            t *= s.t_prev_joint;
            lines[i] = Line {
                p: t.translation.vector,
                d: t.rotation * s.axis.into_inner(),
            };
            t *= Isometry3::from_parts(
                Translation3::identity(),
                UnitQuaternion::from_axis_angle(&s.axis, q[i]),
            );
        }
        (t * self.t_joint7_tip, lines)
    }

    /// Tip pose in the base frame for joint values `q` in the URDF's convention.
    pub fn tip_pose(&self, q: &Joints) -> Isometry3<f64> {
        self.frames(q).0
    }
}

/// `robot: "robot_description[#base=LINK,tip=LINK]"`: the URDF is the
/// text received on the `robot_description` topic (the ROS adapter waits
/// for it), the chain selected as for `urdf:PATH`.
pub const DESCRIPTION_SOURCE: &str = "robot_description";

/// The base and tip links of a chain selection.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct ChainSelection {
    /// Base link; `None` = the URDF's root link.
    pub base: Option<String>,
    /// Tip link; `None` = the end of the seven revolute joints.
    pub tip: Option<String>,
}

/// `Some(selection)` if `robot` names the `robot_description` source
/// (`robot_description[#base=LINK,tip=LINK]`), `None` for any other robot.
pub fn description_source(robot: &str) -> Option<Result<ChainSelection, RobotConfigError>> {
    let rest = robot.strip_prefix(DESCRIPTION_SOURCE)?;
    if !(rest.is_empty() || rest.starts_with('#')) {
        return None;
    }
    Some(
        parse_options(rest.strip_prefix('#'))
            .map(|(base, tip)| ChainSelection {
                base: base.map(str::to_string),
                tip: tip.map(str::to_string),
            })
            .map_err(|what| RobotConfigError::Urdf {
                origin: robot.to_string(),
                what,
            }),
    )
}

/// The model of the URDF text received from `robot_description`, with
/// the chain `sel` (errors name the source and the joint or link).
pub fn robot_from_description(
    text: &str,
    sel: &ChainSelection,
) -> Result<RobotModel, RobotConfigError> {
    robot_from_urdf_str(text, sel.base.as_deref(), sel.tip.as_deref()).map_err(|what| {
        RobotConfigError::Urdf {
            origin: DESCRIPTION_SOURCE.to_string(),
            what,
        }
    })
}

/// Parses `PATH[#base=LINK,tip=LINK]`.
fn parse_spec(spec: &str) -> Result<(&str, Option<&str>, Option<&str>), String> {
    let (path, opts) = match spec.rsplit_once('#') {
        Some((p, o)) => (p, Some(o)),
        None => (spec, None),
    };
    let (base, tip) = parse_options(opts)?;
    if path.is_empty() {
        return Err("no file given (urdf:PATH[#base=LINK,tip=LINK])".into());
    }
    Ok((path, base, tip))
}

/// Parses the `base=LINK,tip=LINK` options (both optional, any order).
fn parse_options(opts: Option<&str>) -> Result<(Option<&str>, Option<&str>), String> {
    let (mut base, mut tip) = (None, None);
    if let Some(o) = opts {
        for kv in o.split(',').filter(|s| !s.is_empty()) {
            match kv.split_once('=') {
                Some(("base", v)) if !v.is_empty() => base = Some(v),
                Some(("tip", v)) if !v.is_empty() => tip = Some(v),
                _ => {
                    return Err(format!(
                        "unknown chain option '{kv}' (expected base=LINK and/or tip=LINK)"
                    ))
                }
            }
        }
    }
    Ok((base, tip))
}

/// Loads `PATH[#base=LINK,tip=LINK]` (the part after `urdf:`), see the
/// module documentation.
pub fn load_robot_urdf(spec: &str) -> Result<RobotModel, RobotConfigError> {
    let err = |what: String| RobotConfigError::Urdf {
        origin: spec.to_string(),
        what,
    };
    let (path, base, tip) = parse_spec(spec).map_err(err)?;
    let text = std::fs::read_to_string(Path::new(path)).map_err(|source| RobotConfigError::Io {
        path: path.into(),
        source,
    })?;
    robot_from_urdf_str(&text, base, tip).map_err(err)
}

/// The model of a URDF text (see the module documentation); errors are
/// plain messages naming the joint or link.
pub fn robot_from_urdf_str(
    text: &str,
    base: Option<&str>,
    tip: Option<&str>,
) -> Result<RobotModel, String> {
    let c = chain_from_urdf_str(text, base, tip)?;
    model_from_chain(&c)
}

/// The chain of a URDF text between `base` and `tip` (defaults as in the
/// module documentation), without the S-R-S checks.
pub fn chain_from_urdf_str(
    text: &str,
    base: Option<&str>,
    tip: Option<&str>,
) -> Result<UrdfChain, String> {
    let robot = urdf_rs::read_from_string(text).map_err(|e| format!("not a readable URDF: {e}"))?;
    let tree = Tree::new(&robot);
    let base = tree.base(base)?;
    let tip = tree.tip(base, tip)?;
    let joints = tree
        .path(base, &tip)
        .ok_or_else(|| format!("link '{tip}' does not hang below '{base}'"))?;
    let (segments, t_joint7_tip) = segments_of(&joints, base, &tip)?;
    Ok(UrdfChain {
        robot_name: robot.name.clone(),
        base_link: base.to_string(),
        tip_link: tip,
        segments,
        t_joint7_tip,
    })
}

/// The links and joints of a URDF, joints found by their child link.
struct Tree<'a> {
    robot: &'a urdf_rs::Robot,
    by_child: HashMap<&'a str, &'a urdf_rs::Joint>,
    links: Vec<&'a str>,
}

fn movable(j: &urdf_rs::Joint) -> bool {
    j.joint_type != urdf_rs::JointType::Fixed
}

fn revolute(j: &urdf_rs::Joint) -> bool {
    matches!(
        j.joint_type,
        urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous
    )
}

impl<'a> Tree<'a> {
    fn new(robot: &'a urdf_rs::Robot) -> Self {
        Tree {
            robot,
            by_child: robot
                .joints
                .iter()
                .map(|j| (j.child.link.as_str(), j))
                .collect(),
            links: robot.links.iter().map(|l| l.name.as_str()).collect(),
        }
    }

    /// The named base link, or else the one root link.
    fn base<'b>(&self, base: Option<&'b str>) -> Result<&'b str, String>
    where
        'a: 'b,
    {
        match base {
            Some(b) => {
                if !self.links.contains(&b) {
                    return Err(format!("no link '{b}' (base)"));
                }
                Ok(b)
            }
            None => {
                let roots: Vec<&str> = self
                    .links
                    .iter()
                    .copied()
                    .filter(|l| !self.by_child.contains_key(l))
                    .collect();
                match roots.as_slice() {
                    [r] => Ok(*r),
                    _ => Err(format!(
                        "{} root links; name one with #base=LINK",
                        roots.len()
                    )),
                }
            }
        }
    }

    /// Path base → link as joints, or None if `base` is not an ancestor.
    fn path(&self, base: &str, link: &str) -> Option<Vec<&'a urdf_rs::Joint>> {
        let mut out = Vec::new();
        let mut l = link;
        while l != base {
            let j = self.by_child.get(l)?;
            out.push(*j);
            l = j.parent.link.as_str();
            if out.len() > self.robot.joints.len() {
                return None; // a cycle
            }
        }
        out.reverse();
        Some(out)
    }

    /// The named tip link, or else the end of the one chain of 7 revolute
    /// joints below `base`, followed down its fixed joints.
    fn tip(&self, base: &str, tip: Option<&str>) -> Result<String, String> {
        if let Some(t) = tip {
            if !self.links.contains(&t) {
                return Err(format!("no link '{t}' (tip)"));
            }
            return Ok(t.to_string());
        }
        // Links with exactly 7 movable joints above them, all revolute.
        let arm: Vec<&str> = self
            .links
            .iter()
            .copied()
            .filter(|l| {
                self.path(base, l).is_some_and(|p| {
                    p.iter().filter(|j| movable(j)).count() == 7
                        && p.iter().filter(|j| movable(j)).all(|j| revolute(j))
                })
            })
            .collect();
        if arm.is_empty() {
            return Err(format!("no chain of 7 revolute joints below link '{base}'"));
        }
        // All must hang below the same seventh joint.
        let seventh = |l: &str| {
            self.path(base, l)
                .and_then(|p| p.into_iter().filter(|j| movable(j)).nth(6))
                .map(|j| j.child.link.clone())
        };
        let s0 = seventh(arm[0]);
        if arm.iter().any(|l| seventh(l) != s0) {
            return Err("several chains of 7 revolute joints; name the tip with #tip=LINK".into());
        }
        // Down from the seventh joint's child while one fixed joint leads on.
        let mut t = s0.unwrap_or_default();
        loop {
            let kids: Vec<&str> = self
                .robot
                .joints
                .iter()
                .filter(|j| j.parent.link == t && !movable(j))
                .map(|j| j.child.link.as_str())
                .collect();
            match kids.as_slice() {
                [k] => t = k.to_string(),
                _ => return Ok(t),
            }
        }
    }
}

/// The 7 revolute segments of the joints from `base` to `tip` (fixed joints
/// folded into the next segment) and the fixed transform after the last.
fn segments_of(
    joints: &[&urdf_rs::Joint],
    base: &str,
    tip: &str,
) -> Result<(Vec<Segment>, Isometry3<f64>), String> {
    let mut segments = Vec::new();
    let mut acc = Isometry3::identity();
    for j in joints {
        let t = pose_of(&j.origin);
        match j.joint_type {
            urdf_rs::JointType::Fixed => acc *= t,
            urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => {
                if j.mimic.is_some() {
                    return Err(format!("joint '{}' mimics another joint", j.name));
                }
                let a = Vector3::from(j.axis.xyz.0);
                let axis = Unit::try_new(a, 1e-12)
                    .ok_or_else(|| format!("joint '{}' has a zero axis", j.name))?;
                segments.push(Segment {
                    name: j.name.clone(),
                    t_prev_joint: acc * t,
                    axis,
                    limit: j.limit.clone(),
                    continuous: j.joint_type == urdf_rs::JointType::Continuous,
                });
                acc = Isometry3::identity();
            }
            _ => {
                return Err(format!(
                    "joint '{}' between '{base}' and '{tip}' is {:?}, not revolute",
                    j.name, j.joint_type
                ))
            }
        }
    }
    if segments.len() != 7 {
        return Err(format!(
            "{} revolute joints between '{base}' and '{tip}', not 7",
            segments.len()
        ));
    }
    Ok((segments, acc))
}

fn pose_of(p: &urdf_rs::Pose) -> Isometry3<f64> {
    let [x, y, z] = p.xyz.0;
    let [r, pi, ya] = p.rpy.0;
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_euler_angles(r, pi, ya),
    )
}

/// Closest points of two lines; `None` when parallel.
fn closest(a: &Line, b: &Line) -> Option<(Vector3<f64>, Vector3<f64>)> {
    let n = a.d.cross(&b.d);
    let nn = n.norm_squared();
    if nn < 1e-12 {
        return None;
    }
    let w = b.p - a.p;
    let ta = w.cross(&b.d).dot(&n) / nn;
    let tb = w.cross(&a.d).dot(&n) / nn;
    Some((a.p + a.d * ta, b.p + b.d * tb))
}

/// Distance of a point from a line.
fn dist_point_line(p: &Vector3<f64>, l: &Line) -> f64 {
    (p - l.p).cross(&l.d).norm()
}

/// Distance between two lines (parallel ones included).
fn dist_lines(a: &Line, b: &Line) -> f64 {
    match closest(a, b) {
        Some((pa, pb)) => (pa - pb).norm(),
        None => dist_point_line(&b.p, a),
    }
}

/// Axes of the closed-form convention at zero, in the base frame.
const MODEL_AXES: [[f64; 3]; 7] = [
    [0., 0., 1.],
    [0., 1., 0.],
    [0., 0., 1.],
    [0., -1., 0.],
    [0., 0., 1.],
    [0., 1., 0.],
    [0., 0., 1.],
];

/// Configurations (URDF convention) on which the S-R-S checks are repeated.
const CHECK_CONFIGS: [[f64; 7]; 4] = [
    [0.0; 7],
    [0.3, 0.7, -0.4, -1.1, 0.6, 0.9, -0.2],
    [-1.2, -0.5, 1.3, 0.8, -0.9, -1.0, 2.0],
    [2.1, 1.2, 0.2, -0.5, 2.2, 0.4, -1.4],
];

/// The S-R-S checks of one configuration; errors name the joint and offset.
fn check_srs(c: &UrdfChain, l: &[Line; 7], at: &str) -> Result<(), String> {
    let n = |i: usize| format!("joint '{}' (A{})", c.segments[i].name, i + 1);
    let miss = |i: usize, what: &str, d: f64| {
        Err(format!(
            "not an S-R-S arm: the axis of {} misses {what} by {d:.6} m{at}",
            n(i)
        ))
    };
    // Shoulder: axes 1, 2, 3 meet in one point.
    let (s1, s2) = closest(&l[0], &l[1])
        .ok_or_else(|| format!("not an S-R-S arm: {} is parallel to A1{at}", n(1)))?;
    let d = (s1 - s2).norm();
    if d > AXIS_OFFSET_TOL_M {
        return miss(1, "the A1 axis (shoulder offset)", d);
    }
    let s = (s1 + s2) / 2.0;
    let d = dist_point_line(&s, &l[2]);
    if d > AXIS_OFFSET_TOL_M {
        return miss(2, "the shoulder (where the A1 and A2 axes meet)", d);
    }
    // Elbow: A4 meets the shoulder–elbow line (A3) and the elbow–wrist line (A5).
    let d = dist_lines(&l[3], &l[2]);
    if d > AXIS_OFFSET_TOL_M {
        return miss(3, "the shoulder–elbow line, the A3 axis (elbow offset)", d);
    }
    let d = dist_lines(&l[3], &l[4]);
    if d > AXIS_OFFSET_TOL_M {
        return miss(3, "the elbow–wrist line, the A5 axis (elbow offset)", d);
    }
    // Wrist: axes 5, 6, 7 meet in one point.
    let (w6, w7) = closest(&l[5], &l[6])
        .ok_or_else(|| format!("not an S-R-S arm: {} is parallel to A6{at}", n(6)))?;
    let d = (w6 - w7).norm();
    if d > AXIS_OFFSET_TOL_M {
        return miss(6, "the A6 axis (wrist offset)", d);
    }
    let w = (w6 + w7) / 2.0;
    let d = dist_point_line(&w, &l[4]);
    if d > AXIS_OFFSET_TOL_M {
        return miss(4, "the wrist (where the A6 and A7 axes meet)", d);
    }
    Ok(())
}

/// The model of a chain: S-R-S checks, derivation, verification.
pub fn model_from_chain(c: &UrdfChain) -> Result<RobotModel, String> {
    for (k, q) in CHECK_CONFIGS.iter().enumerate() {
        let at = if k == 0 {
            " in the zero configuration".to_string()
        } else {
            format!(" at q = {q:?} rad")
        };
        let (_, l) = c.frames(&Joints::from(*q));
        check_srs(c, &l, &at)?;
    }
    // Zero configuration: directions and signs, then the link lengths.
    let (t_tip0, l) = c.frames(&Joints::zeros());
    let signs = axis_signs(c, &l)?;
    let [d_bs, d_se, d_ew, d_wf] = link_lengths(c, &l, &t_tip0)?;
    let limits = joint_limits(c)?;
    let r_tool: Matrix3<f64> = *t_tip0.rotation.to_rotation_matrix().matrix();
    let model = RobotModel {
        name: if c.robot_name.is_empty() {
            "urdf".to_string()
        } else {
            c.robot_name.clone()
        },
        base_frame: c.base_link.clone(),
        joint_names: c.joint_names(),
        d_bs_m: d_bs,
        d_se_m: d_se,
        d_ew_m: d_ew,
        d_wf_m: d_wf,
        tool: Tool {
            length_m: 0.0,
            r_flange_tcp: *Rotation3::from_matrix(&r_tool).matrix(),
        },
        limits,
        joint_signs: signs,
    };
    verify(c, &model)?;
    Ok(model)
}

/// `joint 'NAME' (Ai)` of segment `i`, for errors.
fn joint_text(c: &UrdfChain, i: usize) -> String {
    format!("joint '{}' (A{})", c.segments[i].name, i + 1)
}

/// The sign of each joint's axis `l` at zero against the closed-form
/// convention's axis (an error if not parallel to it).
fn axis_signs(c: &UrdfChain, l: &[Line; 7]) -> Result<[f64; 7], String> {
    let n = |i: usize| joint_text(c, i);
    let mut signs = [1.0; 7];
    for i in 0..7 {
        let m = Vector3::from(MODEL_AXES[i]);
        let dot = l[i].d.dot(&m);
        if dot.abs() < (1.0 - AXIS_ANGLE_TOL_RAD * AXIS_ANGLE_TOL_RAD / 2.0).min(1.0 - 1e-12) {
            return Err(format!(
                "{} turns about ({:.6}, {:.6}, {:.6}) in the base frame '{}' at zero; the \
                 closed-form convention needs ±({}, {}, {}) there (A1 along the base z axis, \
                 A2 about the base y axis, zero = arm stretched up): choose another base link \
                 (#base=LINK) or describe the arm that way",
                n(i),
                l[i].d.x,
                l[i].d.y,
                l[i].d.z,
                c.base_link,
                m.x,
                m.y,
                m.z
            ));
        }
        signs[i] = dot.signum();
    }
    Ok(signs)
}

/// d_bs, d_se, d_ew and d_wf \[m\] of the chain at zero, from its axes `l`
/// and its tip pose `t_tip0`: the shoulder on the base z axis, the tip on
/// the last axis, every length within the model's bounds.
fn link_lengths(c: &UrdfChain, l: &[Line; 7], t_tip0: &Isometry3<f64>) -> Result<[f64; 4], String> {
    let n = |i: usize| joint_text(c, i);
    let d = dist_point_line(&Vector3::zeros(), &l[0]);
    if d > AXIS_OFFSET_TOL_M {
        return Err(format!(
            "the axis of {} passes {d:.6} m from the origin of the base link '{}'; the model \
             needs it on the base z axis (choose another base link with #base=LINK)",
            n(0),
            c.base_link
        ));
    }
    let ez = Vector3::z();
    let (s, _) = closest(&l[0], &l[1]).expect("checked");
    let (e, _) = closest(&l[2], &l[3]).expect("checked: A3 ⟂ A4 at zero");
    let (w, _) = closest(&l[5], &l[6]).expect("checked");
    let d_bs = s.dot(&ez);
    let d_se = (e - s).dot(&ez);
    let d_ew = (w - e).dot(&ez);
    let p_tip = t_tip0.translation.vector;
    let d_wf = (p_tip - w).dot(&ez);
    let lateral = (p_tip - w - ez * d_wf).norm();
    if lateral > AXIS_OFFSET_TOL_M {
        return Err(format!(
            "the tip link '{}' lies {lateral:.6} m off the axis of {}; the model takes the \
             tool along the flange z axis only (choose another tip with #tip=LINK)",
            c.tip_link,
            n(6)
        ));
    }
    for (what, v, min) in [
        ("base to shoulder (d_bs)", d_bs, 0.0),
        ("shoulder to elbow (d_se)", d_se, super::robot::LINK_MIN_M),
        ("elbow to wrist (d_ew)", d_ew, super::robot::LINK_MIN_M),
        ("wrist to tip (d_wf)", d_wf, 0.0),
    ] {
        if !(v >= min && v <= super::robot::LINK_MAX_M) {
            return Err(format!(
                "{what} = {v:.6} m along the base z axis at zero must be in [{min}, {}] m \
                 (the arm must stand stretched up at zero)",
                super::robot::LINK_MAX_M
            ));
        }
    }
    Ok([d_bs, d_se, d_ew, d_wf])
}

/// The joint limits \[rad, rad/s, rad/s², rad/s³\]: position and velocity
/// from the URDF; acceleration and jerk from it where it gives all seven,
/// else from the preset with the same position and velocity limits, else
/// multiples of the velocity limits.
fn joint_limits(c: &UrdfChain) -> Result<JointLimits, String> {
    let n = |i: usize| joint_text(c, i);
    let mut pos = [0.0; 7];
    let mut vel = [0.0; 7];
    let mut acc_urdf = [f64::INFINITY; 7];
    let mut jerk_urdf = [f64::INFINITY; 7];
    for (i, sg) in c.segments.iter().enumerate() {
        let lim = &sg.limit;
        pos[i] = if sg.continuous {
            PI
        } else {
            let p = (-lim.lower).min(lim.upper);
            if !(p > 0.0) {
                return Err(format!(
                    "{} has position limits [{}, {}] rad; the model needs lower < 0 < upper",
                    n(i),
                    lim.lower,
                    lim.upper
                ));
            }
            p.min(PI)
        };
        if !(lim.velocity.is_finite() && lim.velocity > 0.0) {
            return Err(format!(
                "{} has no velocity limit (<limit velocity=\"…\"> must be > 0)",
                n(i)
            ));
        }
        vel[i] = lim.velocity;
        acc_urdf[i] = lim.acceleration;
        jerk_urdf[i] = lim.jerk;
    }
    let usable = |v: &[f64; 7]| v.iter().all(|x| x.is_finite() && *x > 0.0);
    let preset = matching_preset(&pos, &vel);
    let acc = if usable(&acc_urdf) {
        acc_urdf
    } else if let Some(p) = &preset {
        p.limits.acceleration_rad_s2
    } else {
        vel.map(|v| v * DEFAULT_ACCEL_PER_VEL)
    };
    let jerk = if usable(&jerk_urdf) {
        jerk_urdf
    } else if let (Some(p), false) = (&preset, usable(&acc_urdf)) {
        p.limits.jerk_rad_s3
    } else {
        acc.map(|a| a * DEFAULT_JERK_PER_ACCEL)
    };
    Ok(JointLimits {
        position_rad: pos,
        velocity_rad_s: vel,
        acceleration_rad_s2: acc,
        jerk_rad_s3: jerk,
    })
}

/// The shipped preset whose position and velocity limits these are (1e-9).
fn matching_preset(pos: &[f64; 7], vel: &[f64; 7]) -> Option<RobotModel> {
    let eq = |a: &[f64; 7], b: &[f64; 7]| a.iter().zip(b).all(|(x, y)| (x - y).abs() <= 1e-9);
    BUILTIN_PRESETS.iter().find_map(|(name, text)| {
        let m = RobotConfig::from_yaml(text, name).ok()?.validate().ok()?;
        (eq(&m.limits.position_rad, pos) && eq(&m.limits.velocity_rad_s, vel)).then_some(m)
    })
}

/// The URDF chain's tip pose equals the model's TCP pose on pseudo-random
/// configurations (1e-6 m / rad), with the joint signs applied.
fn verify(c: &UrdfChain, m: &RobotModel) -> Result<(), String> {
    let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut next = || {
        // xorshift64*: deterministic, no dependency
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        (x.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    };
    for _ in 0..64 {
        let q_model = Joints::from_fn(|i, _| (2.0 * next() - 1.0) * m.limits.position_rad[i]);
        let q_robot = m.to_robot_joints(&q_model);
        let t_urdf = c.tip_pose(&q_robot);
        let t_model = chain(m, &q_model).t_base_tcp;
        let dp = (t_urdf.translation.vector - t_model.translation.vector).norm();
        let dr = t_urdf.rotation.angle_to(&t_model.rotation);
        if dp > AXIS_OFFSET_TOL_M || dr > AXIS_ANGLE_TOL_RAD {
            return Err(format!(
                "the chain does not match the S-R-S model: at q = {:?} rad the tip '{}' is \
                 {dp:.6} m and {dr:.6} rad away from the model's",
                q_robot.as_slice(),
                c.tip_link
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spec_syntax() {
        assert_eq!(parse_spec("a.urdf").unwrap(), ("a.urdf", None, None));
        assert_eq!(
            parse_spec("/x/a.urdf#tip=ee,base=world").unwrap(),
            ("/x/a.urdf", Some("world"), Some("ee"))
        );
        assert!(parse_spec("a.urdf#foo=1").is_err());
        assert!(parse_spec("#base=a").is_err());
    }

    #[test]
    fn line_distances() {
        let a = Line {
            p: Vector3::zeros(),
            d: Vector3::z(),
        };
        let b = Line {
            p: Vector3::new(0.0825, 0.0, 0.5),
            d: Vector3::y(),
        };
        assert!((dist_lines(&a, &b) - 0.0825).abs() < 1e-15);
        let c = Line {
            p: Vector3::new(0.0, 0.3, 0.0),
            d: Vector3::z(),
        };
        assert!((dist_lines(&a, &c) - 0.3).abs() < 1e-15);
    }
}
