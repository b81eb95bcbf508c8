//! Reading task poses for the analyses: one pose per CSV line or JSON entry,
//! each either a TCP pose `x,y,z,qx,qy,qz,qw` (\[m\], unit quaternion) in the
//! base frame or a parameter vector p `r_ref,γ_ref,β_ref,γ_EE,β_EE,ψ_EE`
//! (\[m\], \[rad\], eq. 20). Parsing is pure (text in, values out).

use crate::kinematics::tsp::project_parts;
use crate::kinematics::{RobotModel, TaskParams};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};

/// One pose as given.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PoseSpec {
    /// TCP pose x, y, z \[m\], qx, qy, qz, qw in the base frame.
    Pose([f64; 7]),
    /// Parameter vector p (eq. 20).
    Params([f64; 6]),
}

impl PoseSpec {
    /// From 6 (p) or 7 (pose) numbers.
    pub fn from_values(v: &[f64]) -> Result<Self, String> {
        if v.iter().any(|x| !x.is_finite()) {
            return Err(format!("non-finite value in {v:?}"));
        }
        match v.len() {
            7 => Ok(PoseSpec::Pose([v[0], v[1], v[2], v[3], v[4], v[5], v[6]])),
            6 => Ok(PoseSpec::Params([v[0], v[1], v[2], v[3], v[4], v[5]])),
            n => Err(format!(
                "a pose needs 7 numbers (x,y,z,qx,qy,qz,qw) or 6 (p), got {n}"
            )),
        }
    }

    /// The parameter vector p: TSP of a pose (eqs. 25–27), or p itself.
    /// Errors on a non-unit quaternion or a pose without wrist position.
    pub fn to_params(&self, robot: &RobotModel) -> Result<TaskParams, String> {
        match *self {
            PoseSpec::Params(v) => Ok(TaskParams {
                r_ref_m: v[0],
                gamma_ref_rad: v[1],
                beta_ref_rad: v[2],
                gamma_ee_rad: v[3],
                beta_ee_rad: v[4],
                psi_ee_rad: v[5],
            }),
            PoseSpec::Pose(v) => {
                let q = Quaternion::new(v[6], v[3], v[4], v[5]);
                if (q.norm() - 1.0).abs() > 1e-3 {
                    return Err(format!("quaternion norm {:.6} is not 1", q.norm()));
                }
                let r = UnitQuaternion::from_quaternion(q)
                    .to_rotation_matrix()
                    .into_inner();
                project_parts(robot, &Vector3::new(v[0], v[1], v[2]), &r, 0.0)
                    .map_err(|e| e.to_string())
            }
        }
    }
}

/// Parses a list of poses from CSV (one pose per line, comma-separated;
/// blank lines, `#` comments and a non-numeric header line are skipped) or
/// JSON (an array whose entries are arrays of numbers or objects with a
/// `"pose"` or `"p"` array). JSON is recognized by a leading `[`.
pub fn parse_pose_list(text: &str) -> Result<Vec<PoseSpec>, String> {
    let t = text.trim_start();
    let out = if t.starts_with('[') {
        let v: serde_json::Value = serde_json::from_str(t).map_err(|e| format!("JSON: {e}"))?;
        let arr = v.as_array().ok_or("JSON: expected an array of poses")?;
        arr.iter()
            .enumerate()
            .map(|(i, e)| {
                let nums = match e {
                    serde_json::Value::Array(a) => a,
                    serde_json::Value::Object(o) => o
                        .get("pose")
                        .or_else(|| o.get("p"))
                        .and_then(|x| x.as_array())
                        .ok_or(format!("JSON entry {i}: needs a \"pose\" or \"p\" array"))?,
                    _ => return Err(format!("JSON entry {i}: not an array or object")),
                };
                let v: Option<Vec<f64>> = nums.iter().map(|x| x.as_f64()).collect();
                let v = v.ok_or(format!("JSON entry {i}: non-numeric value"))?;
                PoseSpec::from_values(&v).map_err(|e| format!("JSON entry {i}: {e}"))
            })
            .collect::<Result<Vec<_>, _>>()?
    } else {
        let mut out = Vec::new();
        for (ln, line) in text.lines().enumerate() {
            let l = line.trim();
            if l.is_empty() || l.starts_with('#') {
                continue;
            }
            let v: Result<Vec<f64>, _> = l.split(',').map(|x| x.trim().parse::<f64>()).collect();
            match v {
                Ok(v) => out
                    .push(PoseSpec::from_values(&v).map_err(|e| format!("line {}: {e}", ln + 1))?),
                Err(_) if out.is_empty() && l.chars().any(|c| c.is_ascii_alphabetic()) => {
                    continue; // header
                }
                Err(e) => return Err(format!("line {}: {e} in '{l}'", ln + 1)),
            }
        }
        out
    };
    if out.is_empty() {
        return Err("no poses found".into());
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_and_json() {
        let c = parse_pose_list("x,y,z,qx,qy,qz,qw\n0.5,0,0.6,0,1,0,0\n# c\n0.6,0.1,0.7,0.7,0\n")
            .unwrap_err();
        assert!(c.contains("line 4"), "{c}");
        let c = parse_pose_list("x,y\n0.5,0,0.6,0,1,0,0\n0.6,0,0.2,0.1,0.4,0\n").unwrap();
        assert_eq!(c.len(), 2);
        assert!(matches!(c[1], PoseSpec::Params(_)));
        let j = parse_pose_list(r#"[[0.5,0,0.6,0,1,0,0], {"p":[0.6,0,0.2,0.1,0.4,0]}]"#).unwrap();
        assert_eq!(j.len(), 2);
        assert!(parse_pose_list("[]").is_err());
    }
}
