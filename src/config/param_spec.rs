//! The one table of a node's parameters: per parameter its name, range,
//! whether it is read-only at run time, and its description. The range
//! checks, the read-only set and the ROS parameter descriptors
//! (`crate::ros::params`) are all made from it; the defaults are the typed
//! structs' `Default`. Pure: no ROS types here.

use super::robot::RobotConfigError;

/// Why a node parameter set was refused. The `Display` text is what a
/// rejected `set_parameters` call returns as its reason.
#[derive(Debug, thiserror::Error)]
pub enum NodeConfigError {
    /// A number outside its range.
    #[error("{name} = {value} out of range {range}")]
    OutOfRange {
        /// Parameter name.
        name: &'static str,
        /// The offending value, formatted.
        value: String,
        /// The allowed range, e.g. `[0, 1]`.
        range: String,
    },
    /// A value that is wrong for another reason.
    #[error("{name}: {what}")]
    Invalid {
        /// Parameter name.
        name: &'static str,
        /// What is wrong.
        what: String,
    },
    /// The robot could not be loaded.
    #[error("robot: {0}")]
    Robot(#[from] RobotConfigError),
    /// Parameter values that do not fit the schema (unknown name, wrong type).
    #[error("parameters of {node}: {}", super::yaml_error_text(.source))]
    Schema {
        /// Node name.
        node: String,
        /// The cause.
        source: yaml_serde::Error,
    },
}

/// The numeric range of a parameter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ParamRange {
    /// No numeric range.
    None,
    /// lo ≤ v ≤ hi.
    Closed(f64, f64),
    /// lo < v ≤ hi.
    LeftOpen(f64, f64),
    /// Exactly n values, each lo < v ≤ hi.
    EachLeftOpen(usize, f64, f64),
}

impl ParamRange {
    /// The range as the errors, the descriptions and the README state it,
    /// e.g. `[0, 1]`, `(0, 720]`, `7 values in (0, 90]`; empty for none.
    pub fn text(&self) -> String {
        match *self {
            ParamRange::None => String::new(),
            ParamRange::Closed(lo, hi) => format!("[{lo}, {hi}]"),
            ParamRange::LeftOpen(lo, hi) => format!("({lo}, {hi}]"),
            ParamRange::EachLeftOpen(n, lo, hi) => format!("{n} values in ({lo}, {hi}]"),
        }
    }

    /// The bounds `(from, to)` advertised to ROS (open ends included: ROS
    /// ranges are closed), if the range is one number's.
    pub fn bounds(&self) -> Option<(f64, f64)> {
        match *self {
            ParamRange::Closed(lo, hi) | ParamRange::LeftOpen(lo, hi) => Some((lo, hi)),
            ParamRange::None | ParamRange::EachLeftOpen(..) => None,
        }
    }

    /// Whether the finite value `v` is inside one number's range.
    fn admits(&self, v: f64) -> bool {
        match *self {
            ParamRange::Closed(lo, hi) => v.is_finite() && v >= lo && v <= hi,
            ParamRange::LeftOpen(lo, hi) | ParamRange::EachLeftOpen(_, lo, hi) => {
                v.is_finite() && v > lo && v <= hi
            }
            ParamRange::None => true,
        }
    }
}

/// A parameter's value as its range check reads it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ParamNum<'a> {
    /// Not a number (string, bool, enum): nothing to range-check.
    None,
    /// A floating-point value.
    Float(f64),
    /// An integer value.
    Int(i64),
    /// A list of floating-point values.
    Floats(&'a [f64]),
}

/// A check of a parameter struct beyond one parameter's range.
pub type ExtraCheck<T> = fn(&T) -> Result<(), NodeConfigError>;

/// One row of a node's parameter table (`T`: the typed parameter struct).
pub struct ParamSpec<T: 'static> {
    /// The ROS parameter name (= the struct field's).
    pub name: &'static str,
    /// The numeric range.
    pub range: ParamRange,
    /// Whether a run-time change is refused.
    pub read_only: bool,
    /// What it is, with its unit; the range is appended in the ROS
    /// descriptor ([`ParamSpec::describe`]).
    pub description: &'static str,
    /// The value the range applies to.
    pub value: for<'a> fn(&'a T) -> ParamNum<'a>,
    /// A check beyond the range, run right after it (e.g. a string not
    /// empty, or a constraint between two parameters).
    pub extra: Option<ExtraCheck<T>>,
}

impl<T> ParamSpec<T> {
    /// The description with the range appended, as `describe_parameters`
    /// reports it.
    pub fn describe(&self) -> String {
        match self.range {
            ParamRange::None => self.description.to_string(),
            r => format!("{}, {}", self.description, r.text()),
        }
    }

    /// The range check of this parameter in `t`, then its extra check.
    pub fn check(&self, t: &T) -> Result<(), NodeConfigError> {
        let out_of_range = |value: String| NodeConfigError::OutOfRange {
            name: self.name,
            value,
            range: self.range.text(),
        };
        match (self.value)(t) {
            ParamNum::Float(v) if !self.range.admits(v) => return Err(out_of_range(v.to_string())),
            ParamNum::Int(v) if !self.range.admits(v as f64) => {
                return Err(out_of_range(v.to_string()))
            }
            ParamNum::Floats(vs) => {
                if let ParamRange::EachLeftOpen(n, ..) = self.range {
                    if vs.len() != n || !vs.iter().all(|&v| self.range.admits(v)) {
                        return Err(NodeConfigError::Invalid {
                            name: self.name,
                            what: format!("needs {}, got {vs:?}", self.range.text()),
                        });
                    }
                }
            }
            _ => {}
        }
        self.extra.map_or(Ok(()), |f| f(t))
    }
}

/// Every row's check of `t`, in the table's order; the first failure.
pub fn check_all<T>(table: &[ParamSpec<T>], t: &T) -> Result<(), NodeConfigError> {
    table.iter().try_for_each(|p| p.check(t))
}

/// How many rows of `table` are read-only (the length of
/// [`read_only_names`]).
pub const fn count_read_only<T>(table: &[ParamSpec<T>]) -> usize {
    let (mut i, mut n) = (0, 0);
    while i < table.len() {
        if table[i].read_only {
            n += 1;
        }
        i += 1;
    }
    n
}

/// The names of the read-only rows of `table`, in its order (`N` =
/// [`count_read_only`] of it).
pub const fn read_only_names<T, const N: usize>(table: &[ParamSpec<T>]) -> [&'static str; N] {
    let mut out = [""; N];
    let (mut i, mut k) = (0, 0);
    while i < table.len() {
        if table[i].read_only {
            out[k] = table[i].name;
            k += 1;
        }
        i += 1;
    }
    out
}

/// The check of a string parameter that must not be empty.
pub fn not_empty(name: &'static str, v: &str) -> Result<(), NodeConfigError> {
    if v.is_empty() {
        Err(NodeConfigError::Invalid {
            name,
            what: "must not be empty".into(),
        })
    } else {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_print_as_stated() {
        assert_eq!(ParamRange::Closed(0.25, 10.0).text(), "[0.25, 10]");
        assert_eq!(ParamRange::Closed(-1.0, 10000.0).text(), "[-1, 10000]");
        assert_eq!(ParamRange::LeftOpen(0.0, 720.0).text(), "(0, 720]");
        assert_eq!(ParamRange::Closed(0.0, 0.1).text(), "[0, 0.1]");
        assert_eq!(
            ParamRange::EachLeftOpen(7, 0.0, 90.0).text(),
            "7 values in (0, 90]"
        );
        assert_eq!(ParamRange::None.text(), "");
    }

    #[test]
    fn open_ends_and_non_finite_values_are_out() {
        let r = ParamRange::LeftOpen(0.0, 10.0);
        assert!(!r.admits(0.0) && r.admits(1e-9) && r.admits(10.0) && !r.admits(10.5));
        assert!(!r.admits(f64::NAN) && !r.admits(f64::INFINITY));
        let c = ParamRange::Closed(0.0, 1.0);
        assert!(c.admits(0.0) && c.admits(1.0) && !c.admits(-1e-12));
    }
}
