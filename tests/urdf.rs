//! `robot: "urdf:PATH"`: the KUKA descriptions yield their presets exactly
//! (lengths, limits, IK, μ); a 7-DOF arm with an elbow offset is refused.

use armangle::config::load_robot_preset;
use armangle::config::urdf::chain_from_urdf_str;
use armangle::kinematics::{fk, ik, mu_from_joints, project, Branch, Joints, RobotModel};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn fixture(name: &str) -> String {
    format!("{}/tests/fixtures/urdf/{name}", env!("CARGO_MANIFEST_DIR"))
}

fn load(spec: &str) -> Result<RobotModel, String> {
    load_robot_preset(&format!("urdf:{spec}")).map_err(|e| e.to_string())
}

fn close(a: &[f64], b: &[f64], what: &str) {
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!((x - y).abs() <= 1e-9, "{what}[{i}]: {x} vs {y}");
    }
}

/// Lengths, limits and tool equal the preset's; IK and μ on random poses too,
/// and the URDF's own chain puts its tip on the target at the IK solution
/// (with the joint signs applied).
fn matches_preset(file: &str, preset: RobotModel, names: [&str; 7], signs: [f64; 7]) {
    let m = load(&fixture(file)).unwrap();
    close(
        &[m.d_bs_m, m.d_se_m, m.d_ew_m, m.d_wf_m, m.tool.length_m],
        &[
            preset.d_bs_m,
            preset.d_se_m,
            preset.d_ew_m,
            preset.d_wf_m,
            0.0,
        ],
        "lengths",
    );
    close(
        m.tool.r_flange_tcp.as_slice(),
        preset.tool.r_flange_tcp.as_slice(),
        "tool",
    );
    let (l, p) = (&m.limits, &preset.limits);
    close(&l.position_rad, &p.position_rad, "position");
    close(&l.velocity_rad_s, &p.velocity_rad_s, "velocity");
    close(
        &l.acceleration_rad_s2,
        &p.acceleration_rad_s2,
        "acceleration",
    );
    close(&l.jerk_rad_s3, &p.jerk_rad_s3, "jerk");
    assert_eq!(m.joint_names, names.map(String::from));
    assert_eq!(m.base_frame, "world");
    assert_eq!(m.joint_signs, signs);

    let text = std::fs::read_to_string(fixture(file)).unwrap();
    let urdf = chain_from_urdf_str(&text, None, None).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for _ in 0..2000 {
        let q0 = Joints::from_fn(|i, _| rng.gen_range(-0.95..0.95) * p.position_rad[i]);
        let target = fk(&preset, &q0, 0.0).unwrap().t_base_tcp;
        let pp = project(&preset, &target, 0.0).unwrap();
        let pm = project(&m, &target, 0.0).unwrap();
        let v = |t: &armangle::kinematics::TaskParams| {
            [
                t.r_ref_m,
                t.gamma_ref_rad,
                t.beta_ref_rad,
                t.gamma_ee_rad,
                t.beta_ee_rad,
                t.psi_ee_rad,
            ]
        };
        close(&v(&pp), &v(&pm), "p");
        let lambda = rng.gen_range(-3.1..3.1);
        for b in Branch::ALL {
            let (qp, qm) = (ik(&preset, &pp, lambda, b), ik(&m, &pm, lambda, b));
            let (Ok(qp), Ok(qm)) = (qp, qm) else {
                assert_eq!(qp.is_err(), qm.is_err());
                continue;
            };
            close(qp.as_slice(), qm.as_slice(), "ik");
            let (mp, mm) = (mu_from_joints(&preset, &qp), mu_from_joints(&m, &qm));
            assert!((mp - mm).abs() <= 1e-12, "mu {mp} vs {mm}");
            let t = urdf.tip_pose(&m.to_robot_joints(&qm));
            let dp = (t.translation.vector - target.translation.vector).norm();
            let da = t.rotation.angle_to(&target.rotation);
            assert!(dp < 1e-9 && da < 1e-9, "URDF tip off by {dp} m, {da} rad");
        }
    }
}

#[test]
fn iiwa14_is_its_preset() {
    matches_preset(
        "iiwa14.urdf",
        RobotModel::kuka_iiwa14_r820(),
        [
            "lbr_A1", "lbr_A2", "lbr_A3", "lbr_A4", "lbr_A5", "lbr_A6", "lbr_A7",
        ],
        [1.0; 7],
    );
}

#[test]
fn iiwa7_is_its_preset() {
    matches_preset(
        "iiwa7.urdf",
        RobotModel::kuka_iiwa7_r800(),
        [
            "lbr_A1", "lbr_A2", "lbr_A3", "lbr_A4", "lbr_A5", "lbr_A6", "lbr_A7",
        ],
        [1.0; 7],
    );
}

#[test]
fn lwr4plus_is_its_preset_with_a2_a4_a6_reversed() {
    matches_preset(
        "lwr4plus.urdf",
        RobotModel::kuka_lwr4plus(),
        core::array::from_fn(|i| {
            [
                "lwr_0_joint",
                "lwr_1_joint",
                "lwr_2_joint",
                "lwr_3_joint",
                "lwr_4_joint",
                "lwr_5_joint",
                "lwr_6_joint",
            ][i]
        }),
        [1.0, -1.0, 1.0, -1.0, 1.0, -1.0, 1.0],
    );
}

#[test]
fn panda_elbow_offset_is_refused() {
    let e = load(&fixture("panda.urdf")).unwrap_err();
    assert!(e.contains("panda_joint4"), "{e}");
    assert!(e.contains("0.082500 m"), "{e}");
    assert!(e.contains("not an S-R-S arm"), "{e}");
}

#[test]
fn explicit_base_and_tip() {
    // Tip at the A7 link: the wrist-to-flange length loses the 35 mm flange.
    let m = load(&format!("{}#tip=lbr_link_7", fixture("iiwa14.urdf"))).unwrap();
    assert!((m.d_wf_m - 0.091).abs() < 1e-12);
    let m = load(&format!(
        "{}#base=lbr_link_0,tip=lbr_link_ee",
        fixture("iiwa14.urdf")
    ))
    .unwrap();
    assert_eq!(m.base_frame, "lbr_link_0");
    assert!((m.d_wf_m - 0.126).abs() < 1e-12);
    // A base above which the A1 axis no longer runs through the origin.
    let e = load(&format!("{}#base=lbr_link_1", fixture("iiwa14.urdf"))).unwrap_err();
    assert!(e.contains("revolute joints"), "{e}");
    let e = load(&format!("{}#tip=nowhere", fixture("iiwa14.urdf"))).unwrap_err();
    assert!(e.contains("no link 'nowhere'"), "{e}");
    let e = load(&format!("{}#up=x", fixture("iiwa14.urdf"))).unwrap_err();
    assert!(e.contains("unknown chain option"), "{e}");
}

#[test]
fn shoulder_offset_is_refused_with_its_size() {
    // Move A2 3 mm off the A1 axis (along x, across both axes).
    let text = std::fs::read_to_string(fixture("iiwa14.urdf"))
        .unwrap()
        .replace("xyz=\"0.0 -0.01 0.2125\"", "xyz=\"0.003 -0.01 0.2125\"");
    let e = armangle::config::urdf::robot_from_urdf_str(&text, None, None).unwrap_err();
    assert!(e.contains("lbr_A2") && e.contains("0.003000 m"), "{e}");
    // A wrist offset: A7 4 mm off the A6 axis.
    let text = std::fs::read_to_string(fixture("iiwa7.urdf"))
        .unwrap()
        .replace("xyz=\"0.0 0.0707 0.091\"", "xyz=\"0.004 0.0707 0.091\"");
    let e = armangle::config::urdf::robot_from_urdf_str(&text, None, None).unwrap_err();
    assert!(e.contains("lbr_A7") && e.contains("0.004000 m"), "{e}");
}

#[test]
fn not_a_urdf_is_refused() {
    let e = load("/nonexistent/robot.urdf").unwrap_err();
    assert!(e.contains("/nonexistent/robot.urdf"), "{e}");
    let e = armangle::config::urdf::robot_from_urdf_str(
        "<robot name=\"x\"><link name=\"a\"/></robot>",
        None,
        None,
    )
    .unwrap_err();
    assert!(e.contains("no chain of 7 revolute joints"), "{e}");
}

/// `robot: "robot_description[#base=,tip=]"`: the same chain selection and
/// model as `urdf:PATH`, from the text the node receives on the topic.
#[test]
fn robot_description_source_selects_like_the_file_form() {
    use armangle::config::urdf::{description_source, robot_from_description, ChainSelection};
    assert!(description_source("kuka_iiwa14_r820").is_none());
    assert!(description_source("urdf:robot_description").is_none());
    assert!(description_source("robot_descriptions").is_none());
    assert_eq!(
        description_source("robot_description").unwrap().unwrap(),
        ChainSelection::default()
    );
    let sel = description_source("robot_description#tip=lbr_link_7,base=lbr_link_0")
        .unwrap()
        .unwrap();
    assert_eq!(
        (sel.base.as_deref(), sel.tip.as_deref()),
        (Some("lbr_link_0"), Some("lbr_link_7"))
    );
    let e = description_source("robot_description#top=x")
        .unwrap()
        .unwrap_err();
    assert!(
        e.to_string().contains("unknown chain option 'top=x'"),
        "{e}"
    );

    let text = std::fs::read_to_string(fixture("iiwa14.urdf")).unwrap();
    for (spec, sel) in [
        ("", ChainSelection::default()),
        (
            "#base=lbr_link_0,tip=lbr_link_ee",
            ChainSelection {
                base: Some("lbr_link_0".into()),
                tip: Some("lbr_link_ee".into()),
            },
        ),
    ] {
        let from_topic = robot_from_description(&text, &sel).unwrap();
        let from_file = load(&format!("{}{spec}", fixture("iiwa14.urdf"))).unwrap();
        assert_eq!(format!("{from_topic:?}"), format!("{from_file:?}"));
    }
    // a description that is no S-R-S arm names the source and the joint
    let panda = std::fs::read_to_string(fixture("panda.urdf")).unwrap();
    let e = robot_from_description(&panda, &ChainSelection::default()).unwrap_err();
    assert!(
        e.to_string().starts_with("robot URDF robot_description: "),
        "{e}"
    );
    assert!(e.to_string().contains("panda_joint4"), "{e}");
    // only the node can read the topic
    let e = load_robot_preset("robot_description")
        .unwrap_err()
        .to_string();
    assert!(e.contains("read by armangle_node only"), "{e}");
}
