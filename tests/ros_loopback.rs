//! In-process ROS loopback (feature `ros`): two ros2-client nodes in one
//! process, DDS restricted to 127.0.0.1 on a private domain. Checks that the
//! wire structs round-trip through CDR unchanged, that names resolve with
//! `--ros-args` namespaces, and that the parameter services answer list /
//! get / describe / set with validation and read-only rejection reasons.
#![cfg(feature = "ros")]

use armangle::config::node::NodeParams;
use armangle::ros::args::RosArgs;
use armangle::ros::messages::*;
use armangle::ros::params::{node_options, ParameterServices};
use armangle::ros::{context_for, convert, DiscoveryRange, RosEnv};
use ros2_client::parameters::raw;
use ros2_client::qos::{History, WhenFull};
use ros2_client::rcl_interfaces as rcl;
use ros2_client::{
    Name, NodeName, NodeOptions, ParameterValue, QosProfile, ServiceMapping, ServiceTypeName,
};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// A private domain per test binary run (DDS ports depend on it).
fn env() -> RosEnv {
    RosEnv {
        domain_id: 100 + (std::process::id() % 100) as u16,
        range: DiscoveryRange::Localhost,
    }
}

fn reliable() -> QosProfile {
    QosProfile::subscription_default()
        .reliability_reliable(WhenFull::Wait(Duration::from_millis(50)))
        .history(History::KeepLast { depth: 10 })
}

/// Calls until answered (a request sent before the service matched is lost).
async fn retry<F, Fut, T, E>(f: F) -> T
where
    F: Fn() -> Fut,
    Fut: std::future::Future<Output = Result<T, E>>,
{
    for _ in 0..20 {
        if let Ok(Ok(v)) = tokio::time::timeout(Duration::from_millis(1000), f()).await {
            return v;
        }
    }
    panic!("service did not answer");
}

#[test]
fn messages_and_parameters_round_trip() {
    // two participants, as two processes would have
    let ctx = context_for(env()).expect("context");
    let ctx2 = context_for(env()).expect("second context");
    let args = RosArgs::parse([
        "--ros-args",
        "-r",
        "__ns:=/loop",
        "-r",
        "target_pose:=/loop_target",
    ])
    .unwrap();
    let id = args.identity("armangle_node").unwrap();
    assert_eq!(id.resolve("target_pose").unwrap(), "/loop_target");
    assert_eq!(
        id.resolve("~/arm_angle").unwrap(),
        "/loop/armangle_node/arm_angle"
    );

    // server node: the real parameter stack
    let shared = Arc::new(Mutex::new(NodeParams::default()));
    let changes = Arc::new(Mutex::new(Vec::<f64>::new()));
    let seen = Arc::clone(&changes);
    let opts = node_options(
        Arc::clone(&shared),
        Box::new(move |p: &NodeParams| seen.lock().unwrap().push(p.hysteresis_ratio)),
    );
    let mut server = ctx
        .new_node(NodeName::new(&id.namespace, &id.name).unwrap(), opts)
        .unwrap();
    let services = ParameterServices::new(&mut server, Arc::clone(&shared)).unwrap();
    let t = server
        .create_topic(
            &Name::parse("/loop_target").unwrap(),
            PoseStamped::type_name(),
            &reliable(),
        )
        .unwrap();
    let pose_sub = server
        .create_subscription::<PoseStamped>(&t, Some(reliable()))
        .unwrap();
    let t2 = server
        .create_topic(
            &Name::parse("/loop/diag").unwrap(),
            DiagnosticArray::type_name(),
            &reliable(),
        )
        .unwrap();
    let diag_sub = server
        .create_subscription::<DiagnosticArray>(&t2, Some(reliable()))
        .unwrap();
    let server_spinner = server.spinner().unwrap();
    let server = Arc::new(server);

    // client node
    let mut client = ctx2
        .new_node(
            NodeName::new("/loop", "probe").unwrap(),
            NodeOptions::new().enable_rosout(false),
        )
        .unwrap();
    let pose_pub = client
        .create_publisher::<PoseStamped>(&t, Some(reliable()))
        .unwrap();
    let diag_pub = client
        .create_publisher::<DiagnosticArray>(&t2, Some(reliable()))
        .unwrap();
    let sname = |n: &str| Name::new("/loop/armangle_node", n).unwrap();
    let stype = |t: &str| ServiceTypeName::new("rcl_interfaces", t);
    let set = client
        .create_client::<rcl::SetParametersRequest, rcl::SetParametersResponse>(
            ServiceMapping::Enhanced,
            &sname("set_parameters"),
            &stype("SetParameters"),
            reliable(),
            reliable(),
        )
        .unwrap();
    let describe = client
        .create_client::<rcl::DescribeParametersRequest, rcl::DescribeParametersResponse>(
            ServiceMapping::Enhanced,
            &sname("describe_parameters"),
            &stype("DescribeParameters"),
            reliable(),
            reliable(),
        )
        .unwrap();
    let get = client
        .create_client::<rcl::GetParametersRequest, rcl::GetParametersResponse>(
            ServiceMapping::Enhanced,
            &sname("get_parameters"),
            &stype("GetParameters"),
            reliable(),
            reliable(),
        )
        .unwrap();
    let client_spinner = client.spinner().unwrap();

    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    rt.spawn(async move { server_spinner.spin().await });
    rt.spawn(async move { client_spinner.spin().await });
    rt.spawn(services.serve(Arc::clone(&server)));

    rt.block_on(async {
        // matching takes a moment on a fresh domain; the publish and call
        // loops below retry, this only avoids a first burst of misses
        tokio::time::sleep(Duration::from_millis(1500)).await;

        // --- messages: what goes out comes back bit for bit
        let pose = convert::pose_stamped_from_isometry(
            &nalgebra::Isometry3::translation(0.5, -0.1, 0.6),
            "world",
        );
        let diag = convert::diagnostic_array(
            DiagnosticStatus::WARN,
            "armangle_node",
            "holding",
            "kuka_iiwa14_r820",
            vec![
                ("mu", "0.1".into()),
                ("intervals_deg", "[-1.0, 2.0] (A2+, A6-)".into()),
            ],
        );
        let got_pose = async {
            for _ in 0..50 {
                pose_pub.publish(pose.clone()).unwrap();
                if let Ok(Ok((m, _))) =
                    tokio::time::timeout(Duration::from_millis(200), pose_sub.async_take()).await
                {
                    return m;
                }
            }
            panic!("no pose");
        }
        .await;
        assert_eq!(got_pose, pose);
        diag_pub.publish(diag.clone()).unwrap();
        let (got_diag, _) = tokio::time::timeout(Duration::from_secs(5), diag_sub.async_take())
            .await
            .unwrap()
            .unwrap();
        assert_eq!(got_diag, diag);

        // --- parameters
        let call_set = |name: &str, v: ParameterValue| {
            let req = rcl::SetParametersRequest {
                parameter: vec![raw::Parameter {
                    name: name.into(),
                    value: v.into(),
                }],
            };
            let set = &set;
            async move {
                retry(|| set.async_call_service(req.clone()))
                    .await
                    .results
                    .remove(0)
            }
        };
        let r = call_set("robot", ParameterValue::String("kuka_lwr4plus".into())).await;
        assert!(!r.successful);
        assert_eq!(r.reason, "read-only at run time: robot");
        let r = call_set("hysteresis_ratio", ParameterValue::Double(1.5)).await;
        assert!(!r.successful && r.reason.contains("[0, 1]"), "{}", r.reason);
        let r = call_set("hysteresis_ratio", ParameterValue::Double(0.25)).await;
        assert!(r.successful, "{}", r.reason);
        assert_eq!(shared.lock().unwrap().hysteresis_ratio, 0.25);
        assert_eq!(changes.lock().unwrap().last(), Some(&0.25));

        let g = retry(|| {
            get.async_call_service(rcl::GetParametersRequest {
                names: vec!["hysteresis_ratio".into(), "cycle_period_us".into()],
            })
        })
        .await;
        assert_eq!(
            ParameterValue::from(g.values[0].clone()),
            ParameterValue::Double(0.25)
        );
        assert_eq!(
            ParameterValue::from(g.values[1].clone()),
            ParameterValue::Integer(1000)
        );

        let d = retry(|| {
            describe.async_call_service(rcl::DescribeParametersRequest {
                names: vec!["robot".into(), "hysteresis_ratio".into()],
            })
        })
        .await;
        assert!(d.values[0].read_only);
        assert!(!d.values[1].read_only);
        assert_eq!(d.values[1].floating_point_range[0].to_value, 1.0);
    });
    rt.shutdown_timeout(Duration::from_millis(500));
}
