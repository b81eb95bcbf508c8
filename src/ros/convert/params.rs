//! QoS profiles and ROS parameter values.

use super::*;

/// Topic QoS config → ros2-client profile. Reliable writers fail at once when
/// the window is full (they never block the I/O thread).
pub fn qos_profile(c: &QosConfig) -> QosProfile {
    let reliability = match c.reliability {
        ReliabilityConfig::BestEffort => Reliability::BestEffort,
        ReliabilityConfig::Reliable => Reliability::Reliable {
            when_full: WhenFull::Fail,
        },
    };
    let durability = match c.durability {
        DurabilityConfig::Volatile => Durability::Volatile,
        DurabilityConfig::TransientLocal => Durability::TransientLocal,
    };
    QosProfile::subscription_default()
        .reliability(reliability)
        .durability(durability)
        .history(History::KeepLast {
            depth: c.history_depth as usize,
        })
}

// ---------------------------------------------------------------- parameters

/// A YAML value (from a typed params struct) → ROS parameter value. Integers
/// → Integer, floats → Double, lists by their element type (a list mixing
/// ints and floats → DoubleArray). `None` for maps and nulls.
pub fn yaml_to_parameter(v: &Value) -> Option<ParameterValue> {
    Some(match v {
        Value::Bool(b) => ParameterValue::Boolean(*b),
        Value::Number(n) if n.is_i64() => ParameterValue::Integer(n.as_i64()?),
        Value::Number(n) => ParameterValue::Double(n.as_f64()?),
        Value::String(s) => ParameterValue::String(s.clone()),
        Value::Sequence(s) => {
            if s.iter().all(Value::is_bool) {
                ParameterValue::BooleanArray(s.iter().filter_map(Value::as_bool).collect())
            } else if s.iter().all(Value::is_i64) {
                ParameterValue::IntegerArray(s.iter().filter_map(Value::as_i64).collect())
            } else if s.iter().all(Value::is_number) {
                ParameterValue::DoubleArray(s.iter().filter_map(Value::as_f64).collect())
            } else if s.iter().all(Value::is_string) {
                ParameterValue::StringArray(
                    s.iter()
                        .filter_map(|x| x.as_str().map(str::to_string))
                        .collect(),
                )
            } else {
                return None;
            }
        }
        _ => return None,
    })
}

/// A ROS parameter value → YAML value (for typed deserialization). `None`
/// for `NotSet`.
pub fn parameter_to_yaml(p: &ParameterValue) -> Option<Value> {
    Some(match p {
        ParameterValue::NotSet => return None,
        ParameterValue::Boolean(b) => Value::Bool(*b),
        ParameterValue::Integer(i) => Value::from(*i),
        ParameterValue::Double(d) => Value::from(*d),
        ParameterValue::String(s) => Value::String(s.clone()),
        ParameterValue::ByteArray(b) => {
            Value::Sequence(b.iter().map(|x| Value::from(*x)).collect())
        }
        ParameterValue::BooleanArray(b) => {
            Value::Sequence(b.iter().map(|x| Value::Bool(*x)).collect())
        }
        ParameterValue::IntegerArray(b) => {
            Value::Sequence(b.iter().map(|x| Value::from(*x)).collect())
        }
        ParameterValue::DoubleArray(b) => {
            Value::Sequence(b.iter().map(|x| Value::from(*x)).collect())
        }
        ParameterValue::StringArray(b) => {
            Value::Sequence(b.iter().map(|x| Value::String(x.clone())).collect())
        }
    })
}
