//! `armangle keystore create DIR` and `armangle keystore enclave DIR NAME`:
//! an SROS2 keystore without the ROS 2 CLI (see `crate::ros::keystore`).

use crate::ros::keystore::{create_enclave, create_keystore, EnclavePolicy};
use clap::Subcommand;
use std::path::PathBuf;

#[derive(Subcommand)]
pub enum KeystoreCmd {
    /// Make the keystore DIR: a 10-year CA (identity and permissions) and the signed governance
    /// (authenticated participants only, everything encrypted). An existing CA is kept.
    ///
    /// Example: armangle keystore create ~/sros2_keystore
    Create {
        /// The keystore directory (made if missing).
        dir: PathBuf,
    },
    /// Make the enclave NAME (e.g. /armangle_node) in keystore DIR: key, certificate
    /// (CN=NAME) and signed permissions; by default it may publish and subscribe everything.
    ///
    /// Example: armangle keystore enclave ~/sros2_keystore /armangle_node
    Enclave {
        /// The keystore directory (made by `armangle keystore create`).
        dir: PathBuf,
        /// The enclave name, as given to `--ros-args --enclave`.
        name: String,
        /// Allow publishing only these topics (repeatable; `/x` is the ROS topic /x, `*` a
        /// wildcard; ROS discovery, /rosout, /parameter_events and services stay allowed).
        #[arg(long, value_name = "PATTERN")]
        publish: Vec<String>,
        /// Allow subscribing only these topics (as --publish).
        #[arg(long, value_name = "PATTERN")]
        subscribe: Vec<String>,
    },
}

/// Runs one `armangle keystore` subcommand; says on stdout what it made.
pub fn keystore(cmd: KeystoreCmd) -> Result<(), String> {
    match cmd {
        KeystoreCmd::Create { dir } => {
            create_keystore(&dir).map_err(|e| e.to_string())?;
            println!("keystore {}", dir.display());
        }
        KeystoreCmd::Enclave {
            dir,
            name,
            publish,
            subscribe,
        } => {
            let policy = EnclavePolicy { publish, subscribe };
            let d = create_enclave(&dir, &name, &policy).map_err(|e| e.to_string())?;
            println!("enclave {}", d.display());
        }
    }
    Ok(())
}
