//! SROS2 / DDS-Security, with the environment and the command line read the
//! way rcl reads them:
//!
//! - security is on only when `ROS_SECURITY_ENABLE` is exactly `true`;
//! - the enclave is `ROS_SECURITY_ENCLAVE_OVERRIDE` if set, else
//!   `--ros-args --enclave NAME` (`-e`), else `/`; its directory is
//!   `$ROS_SECURITY_KEYSTORE/enclaves/NAME`;
//! - `ROS_SECURITY_STRATEGY=Enforce`: an enclave that is missing, incomplete
//!   or refused by DDS stops the process with a [`SecurityError`]; any other
//!   value (Permissive, the default): the participant starts unsecured and a
//!   warning says why.
//!
//! The enclave directory holds the files RustDDS reads by their ROS default
//! names ([`ENCLAVE_FILES`]); `armangle keystore` makes them
//! ([`super::keystore`], feature `security`).

use std::path::{Path, PathBuf};

/// The files of an enclave directory, as rmw_dds_common names them.
pub const ENCLAVE_FILES: [&str; 6] = [
    "identity_ca.cert.pem",
    "cert.pem",
    "key.pem",
    "permissions_ca.cert.pem",
    "governance.p7s",
    "permissions.p7s",
];

/// Why a secured participant could not be set up.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SecurityError {
    /// `ROS_SECURITY_KEYSTORE` is unset or empty.
    #[error("ROS_SECURITY_ENABLE=true but ROS_SECURITY_KEYSTORE is not set")]
    NoKeystore,
    /// The enclave name is not a valid ROS name.
    #[error("enclave name '{name}' is invalid: {why}")]
    BadEnclaveName {
        /// The name as given.
        name: String,
        /// Why.
        why: String,
    },
    /// The enclave directory does not exist.
    #[error("enclave '{enclave}': directory {} does not exist (make it with `armangle keystore enclave {} {enclave}`)", dir.display(), keystore.display())]
    MissingEnclave {
        /// The enclave name.
        enclave: String,
        /// Its directory.
        dir: PathBuf,
        /// The keystore.
        keystore: PathBuf,
    },
    /// A file of the enclave is missing.
    #[error("enclave '{enclave}': {} is missing", dir.join(file).display())]
    MissingFile {
        /// The enclave name.
        enclave: String,
        /// Its directory.
        dir: PathBuf,
        /// The missing file.
        file: &'static str,
    },
    /// DDS refused the enclave (bad certificate, signature, permissions...).
    #[error("enclave '{enclave}' ({}): DDS security refused it: {detail}", dir.display())]
    Refused {
        /// The enclave name.
        enclave: String,
        /// Its directory.
        dir: PathBuf,
        /// RustDDS' error, formatted.
        detail: String,
    },
    /// Security was asked for but this build has no DDS-Security.
    #[error("ROS_SECURITY_ENABLE=true but armangle was built without the `security` feature")]
    NotBuilt,
}

/// `ROS_SECURITY_STRATEGY`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Strategy {
    /// `Enforce`: no secured participant, no process.
    Enforce,
    /// Anything else: fall back to an unsecured participant, with a warning.
    Permissive,
}

/// The security environment variables, as read (unset = `None`).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct SecurityVars {
    /// `ROS_SECURITY_ENABLE`.
    pub enable: Option<String>,
    /// `ROS_SECURITY_STRATEGY`.
    pub strategy: Option<String>,
    /// `ROS_SECURITY_KEYSTORE`.
    pub keystore: Option<String>,
    /// `ROS_SECURITY_ENCLAVE_OVERRIDE`.
    pub enclave_override: Option<String>,
}

impl SecurityVars {
    /// Reads the four variables of this process.
    pub fn from_env() -> Self {
        let v = |k: &str| std::env::var(k).ok();
        SecurityVars {
            enable: v("ROS_SECURITY_ENABLE"),
            strategy: v("ROS_SECURITY_STRATEGY"),
            keystore: v("ROS_SECURITY_KEYSTORE"),
            enclave_override: v("ROS_SECURITY_ENCLAVE_OVERRIDE"),
        }
    }
}

/// What the participant should be.
#[derive(Clone, Debug, PartialEq)]
pub enum SecurityPlan {
    /// `ROS_SECURITY_ENABLE` is not `true`.
    Off,
    /// Secured with the enclave in `dir`.
    Enclave {
        /// The enclave name (`/armangle_node`).
        name: String,
        /// Its directory in the keystore.
        dir: PathBuf,
        /// What to do if DDS refuses it.
        strategy: Strategy,
    },
    /// Permissive, and the enclave is unusable: unsecured, with this warning.
    Unsecured(SecurityError),
}

/// The enclave name: the override, else `--enclave`, else `/`; normalized
/// to `/a/b` with every token a valid ROS name (so it cannot leave the
/// keystore).
fn enclave_name(vars: &SecurityVars, arg: Option<&str>) -> Result<String, SecurityError> {
    let raw = vars
        .enclave_override
        .as_deref()
        .filter(|s| !s.is_empty())
        .or(arg)
        .unwrap_or("/");
    super::args::normalize_namespace(raw).map_err(|e| SecurityError::BadEnclaveName {
        name: raw.to_string(),
        why: e.to_string(),
    })
}

/// Decides the [`SecurityPlan`] from the variables and the `--enclave`
/// argument; with [`Strategy::Enforce`] every problem found here is an
/// error, otherwise it becomes [`SecurityPlan::Unsecured`].
pub fn plan(vars: &SecurityVars, enclave_arg: Option<&str>) -> Result<SecurityPlan, SecurityError> {
    if vars.enable.as_deref() != Some("true") {
        return Ok(SecurityPlan::Off);
    }
    let strategy = if vars.strategy.as_deref() == Some("Enforce") {
        Strategy::Enforce
    } else {
        Strategy::Permissive
    };
    let found = locate(vars, enclave_arg);
    match (found, strategy) {
        (Ok((name, dir)), _) => Ok(SecurityPlan::Enclave {
            name,
            dir,
            strategy,
        }),
        (Err(e), Strategy::Enforce) => Err(e),
        (Err(e), Strategy::Permissive) => Ok(SecurityPlan::Unsecured(e)),
    }
}

/// The enclave's name and directory, checked for every file of [`ENCLAVE_FILES`].
fn locate(
    vars: &SecurityVars,
    enclave_arg: Option<&str>,
) -> Result<(String, PathBuf), SecurityError> {
    if !cfg!(feature = "security") {
        return Err(SecurityError::NotBuilt);
    }
    let keystore = vars
        .keystore
        .as_deref()
        .filter(|s| !s.is_empty())
        .map(PathBuf::from)
        .ok_or(SecurityError::NoKeystore)?;
    let name = enclave_name(vars, enclave_arg)?;
    let dir = enclave_dir(&keystore, &name);
    if !dir.is_dir() {
        return Err(SecurityError::MissingEnclave {
            enclave: name,
            dir,
            keystore,
        });
    }
    if let Some(file) = ENCLAVE_FILES.iter().find(|f| !dir.join(f).is_file()) {
        return Err(SecurityError::MissingFile {
            enclave: name,
            dir,
            file,
        });
    }
    Ok((name, dir))
}

/// `KEYSTORE/enclaves/a/b` of the normalized enclave name `/a/b`.
pub fn enclave_dir(keystore: &Path, name: &str) -> PathBuf {
    let mut d = keystore.join("enclaves");
    for tok in name.split('/').filter(|t| !t.is_empty()) {
        d.push(tok);
    }
    d
}

/// The `--enclave` of this process' command line, read the way rcl reads
/// it: from every `--ros-args` section of `argv` (a command line that does
/// not parse has been refused by the binary already, so it counts as none).
pub fn enclave_from_process_args() -> Option<String> {
    super::args::RosArgs::parse(std::env::args().skip(1))
        .ok()
        .and_then(|a| a.enclave)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn vars(enable: &str, strategy: Option<&str>, keystore: Option<&Path>) -> SecurityVars {
        SecurityVars {
            enable: Some(enable.into()),
            strategy: strategy.map(Into::into),
            keystore: keystore.map(|p| p.to_string_lossy().into_owned()),
            enclave_override: None,
        }
    }

    /// A keystore with enclave `/a/b` holding empty files named as RustDDS expects.
    #[cfg(feature = "security")]
    fn fake_keystore(tag: &str) -> PathBuf {
        let ks = std::env::temp_dir().join(format!("armangle-sec-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&ks);
        let d = ks.join("enclaves/a/b");
        std::fs::create_dir_all(&d).unwrap();
        for f in ENCLAVE_FILES {
            std::fs::write(d.join(f), "x").unwrap();
        }
        std::fs::create_dir_all(ks.join("enclaves/incomplete")).unwrap();
        ks
    }

    #[test]
    fn only_exactly_true_enables() {
        for v in ["", "True", "TRUE", "1", "yes", "true "] {
            assert_eq!(
                plan(&vars(v, Some("Enforce"), None), Some("/x")),
                Ok(SecurityPlan::Off),
                "{v:?}"
            );
        }
        assert_eq!(plan(&SecurityVars::default(), None), Ok(SecurityPlan::Off));
        assert_ne!(plan(&vars("true", None, None), None), Ok(SecurityPlan::Off));
    }

    #[cfg(feature = "security")]
    #[test]
    fn enclave_from_arg_and_override_wins() {
        let ks = fake_keystore("ovr");
        let p = plan(&vars("true", Some("Enforce"), Some(&ks)), Some("/a/b")).unwrap();
        assert_eq!(
            p,
            SecurityPlan::Enclave {
                name: "/a/b".into(),
                dir: ks.join("enclaves/a/b"),
                strategy: Strategy::Enforce
            }
        );
        let mut v = vars("true", Some("Enforce"), Some(&ks));
        v.enclave_override = Some("/a/b".into());
        let p = plan(&v, Some("/nonexistent")).unwrap();
        assert!(
            matches!(p, SecurityPlan::Enclave { ref name, .. } if name == "/a/b"),
            "{p:?}"
        );
        v.enclave_override = Some("/nonexistent".into());
        assert!(matches!(
            plan(&v, Some("/a/b")),
            Err(SecurityError::MissingEnclave { ref enclave, .. }) if enclave == "/nonexistent"
        ));
        std::fs::remove_dir_all(&ks).unwrap();
    }

    #[cfg(feature = "security")]
    #[test]
    fn enforce_fails_and_permissive_falls_back() {
        let ks = fake_keystore("strat");
        let enforce = vars("true", Some("Enforce"), Some(&ks));
        let e = plan(&enforce, Some("/missing")).unwrap_err();
        assert!(matches!(e, SecurityError::MissingEnclave { .. }), "{e:?}");
        assert!(e.to_string().contains("does not exist"), "{e}");
        let e = plan(&enforce, Some("/incomplete")).unwrap_err();
        assert!(
            matches!(
                e,
                SecurityError::MissingFile {
                    file: "identity_ca.cert.pem",
                    ..
                }
            ),
            "{e:?}"
        );
        // the root enclave `/` by default
        assert!(matches!(
            plan(&enforce, None),
            Err(SecurityError::MissingFile { ref enclave, .. }) if enclave == "/"
        ));
        assert_eq!(
            plan(&vars("true", Some("Enforce"), None), Some("/a/b")),
            Err(SecurityError::NoKeystore)
        );
        // names that could leave the keystore are refused
        assert!(matches!(
            plan(&enforce, Some("/../x")),
            Err(SecurityError::BadEnclaveName { .. })
        ));
        for s in [None, Some("Permissive"), Some("enforce")] {
            let p = plan(&vars("true", s, Some(&ks)), Some("/missing")).unwrap();
            assert!(
                matches!(
                    p,
                    SecurityPlan::Unsecured(SecurityError::MissingEnclave { .. })
                ),
                "{s:?}: {p:?}"
            );
            let p = plan(&vars("true", s, Some(&ks)), Some("/a/b")).unwrap();
            assert!(
                matches!(
                    p,
                    SecurityPlan::Enclave {
                        strategy: Strategy::Permissive,
                        ..
                    }
                ),
                "{s:?}: {p:?}"
            );
        }
        std::fs::remove_dir_all(&ks).unwrap();
    }

    #[cfg(not(feature = "security"))]
    #[test]
    fn without_the_feature() {
        let v = vars("true", Some("Enforce"), None);
        assert_eq!(plan(&v, None), Err(SecurityError::NotBuilt));
        let v = vars("true", None, None);
        assert_eq!(
            plan(&v, None),
            Ok(SecurityPlan::Unsecured(SecurityError::NotBuilt))
        );
    }

    #[test]
    fn enclave_dirs() {
        let ks = Path::new("/ks");
        assert_eq!(enclave_dir(ks, "/"), PathBuf::from("/ks/enclaves"));
        assert_eq!(
            enclave_dir(ks, "/armangle_node"),
            PathBuf::from("/ks/enclaves/armangle_node")
        );
        assert_eq!(enclave_dir(ks, "/a/b"), PathBuf::from("/ks/enclaves/a/b"));
    }
}
