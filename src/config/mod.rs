//! Typed, validated configuration loaded from YAML (`msg_config/`).

pub mod node;
pub mod param_spec;
pub mod robot;
pub mod topics;
pub mod urdf;

pub use robot::{load_robot, load_robot_preset, RobotConfig, RobotConfigError};

/// A YAML error's message for a one-line report: each quoted echo of the
/// input (serde quotes the offending value, which may be a whole file read
/// as one string) cut to its first 60 characters; the line and column stay.
pub(crate) fn yaml_error_text(e: &yaml_serde::Error) -> String {
    shorten_quoted(&e.to_string(), 60)
}

fn shorten_quoted(text: &str, keep: usize) -> String {
    let mut out = String::with_capacity(text.len().min(512));
    let mut rest = text;
    while let Some(i) = rest.find('"') {
        out.push_str(&rest[..=i]);
        rest = &rest[i + 1..];
        let Some(j) = rest.find('"') else { break };
        let quoted = &rest[..j];
        if quoted.chars().count() > keep {
            out.extend(quoted.chars().take(keep));
            out.push('…');
        } else {
            out.push_str(quoted);
        }
        out.push('"');
        rest = &rest[j + 1..];
    }
    out.push_str(rest);
    out
}

#[cfg(test)]
mod tests {
    #[test]
    fn quoted_echoes_are_cut() {
        let long = "x".repeat(500);
        let t = super::shorten_quoted(
            &format!("invalid type: string \"{long}\", expected a map at line 1 column 1"),
            60,
        );
        assert_eq!(
            t,
            format!(
                "invalid type: string \"{}…\", expected a map at line 1 column 1",
                "x".repeat(60)
            )
        );
        assert_eq!(super::shorten_quoted("a \"b\" c \"d", 60), "a \"b\" c \"d");
    }
}
