//! Telemetry and the diagnostics status.

use super::*;

/// A scalar → `std_msgs/Float64`.
pub fn float64(x: f64) -> Float64 {
    Float64 { data: x }
}

/// The labels of `~/tracking_error`'s entries, in order.
pub const TRACKING_LABELS: [&str; 8] = [
    "path_error_m",
    "path_error_rad",
    "target_error_m",
    "target_error_rad",
    "lag_s",
    "remaining_m",
    "path_speed_m_s",
    "mode",
];

/// `~/tracking_error`: the flange's error against the path point it is on
/// and against the newest target (position \[m\], orientation \[rad\]), the
/// lag behind the target's schedule \[s\], the path length still ahead
/// \[m\], the speed along the path \[m/s\] and the mode (0 on schedule,
/// 1 slowed, 2 blocked, 3 repositioning), one labelled dimension per entry
/// ([`TRACKING_LABELS`]).
pub fn tracking_multi_array(t: &crate::control::TrackingStatus) -> Float64MultiArray {
    use crate::control::TrackingMode;
    let mode = match t.mode {
        TrackingMode::OnSchedule => 0.0,
        TrackingMode::Slowed => 1.0,
        TrackingMode::Blocked => 2.0,
        TrackingMode::Repositioning => 3.0,
    };
    Float64MultiArray {
        layout: MultiArrayLayout {
            dim: vec![MultiArrayDimension {
                label: TRACKING_LABELS.join(","),
                size: TRACKING_LABELS.len() as u32,
                stride: TRACKING_LABELS.len() as u32,
            }],
            data_offset: 0,
        },
        data: vec![
            t.path_error_m,
            t.path_error_rad,
            t.target_error_m,
            t.target_error_rad,
            t.lag_s,
            t.remaining_m,
            t.path_speed_m_s,
            mode,
        ],
    }
}

/// The label of `null_space_profile`'s single dimension:
/// `lambda_rad: start=<λ_0> step=<Δλ>`, so that sample k is at
/// λ_k = start + k·step \[rad\].
pub fn profile_label(start_rad: f64, step_rad: f64) -> String {
    format!("lambda_rad: start={start_rad:.9} step={step_rad:.9}")
}

/// μ on the λ grid → `std_msgs/Float64MultiArray`: one dimension,
/// `label` = [`profile_label`], `size` = `stride` = n, `data_offset` 0;
/// `data[k]` = μ(λ_k), NaN where λ_k is inadmissible.
pub fn profile_multi_array(start_rad: f64, step_rad: f64, mu: &[f64]) -> Float64MultiArray {
    let n = mu.len() as u32;
    Float64MultiArray {
        layout: MultiArrayLayout {
            dim: vec![MultiArrayDimension {
                label: profile_label(start_rad, step_rad),
                size: n,
                stride: n,
            }],
            data_offset: 0,
        },
        data: mu.to_vec(),
    }
}

/// Admissible intervals as text, degrees with one decimal and the bounding
/// limits, e.g. `[-170.2, 35.1] (A5-, A2+); [60.0, 120.5] (A2+, A3-)`;
/// `full circle` if unbounded, `none` if empty.
pub fn intervals_text(set: &AdmissibleSet) -> String {
    if set.is_empty() {
        return "none".into();
    }
    let bound = |b: Option<crate::kinematics::JointBound>| match b {
        None => "-".to_string(),
        Some(b) => b.to_string(),
    };
    set.intervals()
        .iter()
        .map(|iv| {
            if iv.is_full_circle() {
                "full circle".to_string()
            } else {
                format!(
                    "[{:.1}, {:.1}] ({}, {})",
                    iv.lo_rad.to_degrees(),
                    iv.hi_rad.to_degrees(),
                    bound(iv.lo_bound),
                    bound(iv.hi_bound)
                )
            }
        })
        .collect::<Vec<_>>()
        .join("; ")
}

/// One `diagnostic_msgs/DiagnosticStatus` inside a `DiagnosticArray`
/// stamped now.
pub fn diagnostic_array(
    level: u8,
    name: &str,
    message: &str,
    hardware_id: &str,
    values: Vec<(&str, String)>,
) -> DiagnosticArray {
    DiagnosticArray {
        header: header_now(""),
        status: vec![DiagnosticStatus {
            level,
            name: name.to_string(),
            message: message.to_string(),
            hardware_id: hardware_id.to_string(),
            values: values
                .into_iter()
                .map(|(k, v)| KeyValue {
                    key: k.to_string(),
                    value: v,
                })
                .collect(),
        }],
    }
}
