//! The README's parameter tables agree with the parameter tables the node
//! and the simulator check and describe their parameters from: the same
//! names in the same order, each with the struct's default, the table's
//! range and its read-only flag.

use armangle::config::node::{NodeParams, SimParams};
use armangle::config::param_spec::ParamSpec;
use serde::Serialize;
use yaml_serde::Value;

const HEADER: &str = "| parameter | default | range | read-only | notes |";

/// The rows (parameter, default, range, read-only) of the `index`-th
/// table with [`HEADER`] in the README.
fn readme_table(index: usize) -> Vec<[String; 4]> {
    let readme = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/README.md"))
        .expect("README.md");
    let mut tables = readme.split(HEADER).skip(1);
    let body = tables
        .nth(index)
        .unwrap_or_else(|| panic!("README has no parameter table #{index}"));
    body.lines()
        .skip(2) // the rest of the header line, and the |---| line
        .take_while(|l| l.starts_with('|'))
        .map(|l| {
            let cells: Vec<&str> = l.trim_matches('|').split('|').map(str::trim).collect();
            assert!(
                cells.len() >= 5,
                "README row with {} cells: {l}",
                cells.len()
            );
            let name = cells[0].trim_matches('`');
            [name, cells[1], cells[2], cells[3]].map(str::to_string)
        })
        .collect()
}

/// Whether the README's default `cell` states the YAML value `v`.
fn states(cell: &str, v: &Value) -> bool {
    let num = |s: &str| s.trim().parse::<f64>().ok();
    match v {
        Value::String(s) => cell == format!("`{s}`") || (s.is_empty() && cell == "`\"\"`"),
        Value::Bool(b) => cell == b.to_string(),
        Value::Number(n) => num(cell) == n.as_f64(),
        Value::Sequence(vs) => {
            let Some(inner) = cell.strip_prefix('[').and_then(|c| c.strip_suffix(']')) else {
                return false;
            };
            let cells: Vec<Option<f64>> = inner.split(',').map(num).collect();
            cells.len() == vs.len() && cells.iter().zip(vs).all(|(c, v)| *c == v.as_f64())
        }
        _ => false,
    }
}

fn agree<T: Serialize + Default>(what: &str, table: &[ParamSpec<T>], readme: &[[String; 4]]) {
    let defaults = yaml_serde::to_value(T::default()).expect("serialize the defaults");
    let names = |t: &[ParamSpec<T>]| t.iter().map(|p| p.name).collect::<Vec<_>>();
    let readme_names: Vec<&str> = readme.iter().map(|r| r[0].as_str()).collect();
    assert_eq!(
        readme_names,
        names(table),
        "{what}: the README's parameters differ from the table's (names or order)"
    );
    for (p, [name, default, range, read_only]) in table.iter().zip(readme) {
        let v = defaults.get(p.name).expect("a field per row");
        assert!(
            states(default, v),
            "{what}: README default of {name} is {default}, the struct's is {v:?}"
        );
        assert_eq!(
            *range,
            p.range.text(),
            "{what}: README range of {name} differs from the table's"
        );
        let want = if p.read_only { "✔" } else { "" };
        assert_eq!(
            read_only, want,
            "{what}: README read-only of {name} differs from the table's"
        );
    }
}

#[test]
fn the_node_parameter_table_agrees_with_the_readme() {
    agree("armangle_node", NodeParams::PARAMS, &readme_table(0));
}

#[test]
fn the_simulator_parameter_table_agrees_with_the_readme() {
    agree("srs_sim", SimParams::PARAMS, &readme_table(1));
}

#[test]
fn a_wrong_readme_row_is_caught() {
    let mut rows = readme_table(0);
    rows[2][2] = "[0, 30]".into();
    let r = std::panic::catch_unwind(|| agree("armangle_node", NodeParams::PARAMS, &rows));
    assert!(r.is_err(), "a wrong range passed");
    let mut rows = readme_table(1);
    rows[1][1] = "[0, 0, 0, 0, 0, 0, 0]".into();
    let r = std::panic::catch_unwind(|| agree("srs_sim", SimParams::PARAMS, &rows));
    assert!(r.is_err(), "a wrong default passed");
}
