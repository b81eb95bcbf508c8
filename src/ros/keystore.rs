//! An SROS2 keystore without the ROS 2 CLI (`armangle keystore`), in the
//! layout and with the algorithms of `ros2 security`:
//!
//! ```text
//! KEYSTORE/public/ca.cert.pem            (+ identity_ca / permissions_ca links)
//! KEYSTORE/private/ca.key.pem            (+ identity_ca / permissions_ca links)
//! KEYSTORE/enclaves/governance.xml, governance.p7s
//! KEYSTORE/enclaves/NAME/cert.pem, key.pem, permissions.xml, permissions.p7s,
//!                        identity_ca.cert.pem, permissions_ca.cert.pem, governance.p7s (links)
//! ```
//!
//! One self-signed CA (EC prime256v1, 10 years) is both the identity and the
//! permissions CA; governance and permissions are S/MIME-signed by it
//! (detached PKCS#7 with the TEXT option, which Fast DDS requires as well).

use openssl::asn1::{Asn1Integer, Asn1Time};
use openssl::bn::{BigNum, MsbOption};
use openssl::ec::{EcGroup, EcKey};
use openssl::error::ErrorStack;
use openssl::hash::MessageDigest;
use openssl::nid::Nid;
use openssl::pkcs7::{Pkcs7, Pkcs7Flags};
use openssl::pkey::{PKey, Private};
use openssl::stack::Stack;
use openssl::x509::extension::{BasicConstraints, KeyUsage};
use openssl::x509::{X509Name, X509};
use std::path::{Path, PathBuf};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

/// How long the CA, the enclave certificates and the permissions are valid.
pub const VALIDITY_DAYS: u32 = 3650;

/// The DDS domains the governance and the permissions cover (every valid
/// `ROS_DOMAIN_ID`).
const DOMAINS: (u16, u16) = (0, 232);

/// Topics an enclave always needs, whatever it may publish or subscribe: ROS
/// discovery, `/rosout`, `/parameter_events` and the services.
pub const INFRASTRUCTURE_TOPICS: [&str; 5] = [
    "ros_discovery_info",
    "rt/rosout",
    "rt/parameter_events",
    "rq/*",
    "rr/*",
];

/// Why the keystore could not be made.
#[derive(Debug, thiserror::Error)]
pub enum KeystoreError {
    /// A file operation failed.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// OpenSSL refused an operation.
    #[error("openssl: {what}: {source}")]
    Ssl {
        /// What was being made.
        what: &'static str,
        /// The cause.
        source: ErrorStack,
    },
    /// `enclave` on a directory without a CA.
    #[error("{} is not a keystore (no public/ca.cert.pem and private/ca.key.pem): run `armangle keystore create {}` first", .0.display(), .0.display())]
    NotAKeystore(PathBuf),
    /// An enclave name that is not a valid ROS name.
    #[error("enclave name '{name}': {why}")]
    BadName {
        /// The name.
        name: String,
        /// Why.
        why: String,
    },
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> KeystoreError + '_ {
    move |source| KeystoreError::Io {
        path: path.to_path_buf(),
        source,
    }
}

fn ssl(what: &'static str) -> impl FnOnce(ErrorStack) -> KeystoreError {
    move |source| KeystoreError::Ssl { what, source }
}

/// What an enclave may publish and subscribe, as DDS topic patterns (see
/// [`dds_topic_pattern`]); empty = everything (`rt/*`, `rq/*`, `rr/*` and
/// ROS discovery, as sros2's default policy).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct EnclavePolicy {
    /// Allowed publications; besides these, [`INFRASTRUCTURE_TOPICS`].
    pub publish: Vec<String>,
    /// Allowed subscriptions; besides these, [`INFRASTRUCTURE_TOPICS`].
    pub subscribe: Vec<String>,
}

/// The DDS topic glob of a command-line pattern: a ROS topic name (`/x`,
/// `/arm/*`) becomes its `rt/` DDS name (ros2-client's mapping), anything
/// else (`rq/*`, `ros_discovery_info`) is taken as a DDS name already.
pub fn dds_topic_pattern(p: &str) -> String {
    match p.strip_prefix('/') {
        Some(rest) => format!("rt/{rest}"),
        None => p.to_string(),
    }
}

fn write_file(path: &Path, data: &[u8], private: bool) -> Result<(), KeystoreError> {
    use std::io::Write;
    use std::os::unix::fs::OpenOptionsExt;
    let mut o = std::fs::OpenOptions::new();
    o.write(true).create(true).truncate(true);
    if private {
        o.mode(0o600);
    }
    let mut f = o.open(path).map_err(io(path))?;
    f.write_all(data).map_err(io(path))
}

/// `link` → `target` (relative), replacing what is at `link`.
fn symlink(target: &Path, link: &Path) -> Result<(), KeystoreError> {
    match std::fs::remove_file(link) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(e) => return Err(io(link)(e)),
    }
    std::os::unix::fs::symlink(target, link).map_err(io(link))
}

fn mkdir(path: &Path) -> Result<(), KeystoreError> {
    std::fs::create_dir_all(path).map_err(io(path))
}

/// A new EC prime256v1 key.
fn new_key() -> Result<PKey<Private>, KeystoreError> {
    let group = EcGroup::from_curve_name(Nid::X9_62_PRIME256V1).map_err(ssl("EC group"))?;
    let ec = EcKey::generate(&group).map_err(ssl("EC key"))?;
    PKey::from_ec_key(ec).map_err(ssl("EC key"))
}

fn name(cn: &str) -> Result<X509Name, KeystoreError> {
    let mut b = X509Name::builder().map_err(ssl("X.509 name"))?;
    b.append_entry_by_nid(Nid::COMMONNAME, cn)
        .map_err(ssl("X.509 name"))?;
    Ok(b.build())
}

/// A certificate for `key` named `cn`, signed by `issuer` (self-signed when
/// `None`), valid [`VALIDITY_DAYS`] from now.
fn certificate(
    cn: &str,
    key: &PKey<Private>,
    issuer: Option<(&X509, &PKey<Private>)>,
) -> Result<X509, KeystoreError> {
    let e = ssl("certificate");
    let mut b = X509::builder().map_err(ssl("certificate"))?;
    b.set_version(2).map_err(ssl("certificate"))?;
    let mut serial = BigNum::new().map_err(ssl("serial"))?;
    serial
        .rand(159, MsbOption::MAYBE_ZERO, false)
        .map_err(ssl("serial"))?;
    let serial = Asn1Integer::from_bn(&serial).map_err(ssl("serial"))?;
    b.set_serial_number(&serial).map_err(ssl("serial"))?;
    let subject = name(cn)?;
    b.set_subject_name(&subject).map_err(ssl("certificate"))?;
    b.set_pubkey(key).map_err(ssl("certificate"))?;
    let from = Asn1Time::days_from_now(0).map_err(ssl("validity"))?;
    let to = Asn1Time::days_from_now(VALIDITY_DAYS).map_err(ssl("validity"))?;
    b.set_not_before(&from).map_err(ssl("validity"))?;
    b.set_not_after(&to).map_err(ssl("validity"))?;
    let (issuer_name, signer) = match issuer {
        Some((cert, k)) => (cert.subject_name().to_owned().map_err(ssl("issuer"))?, k),
        None => (name(cn)?, key),
    };
    b.set_issuer_name(&issuer_name).map_err(ssl("issuer"))?;
    let is_ca = issuer.is_none();
    let bc = if is_ca {
        BasicConstraints::new().critical().ca().pathlen(1).build()
    } else {
        BasicConstraints::new().critical().build()
    }
    .map_err(ssl("basic constraints"))?;
    b.append_extension(bc).map_err(ssl("basic constraints"))?;
    if is_ca {
        let ku = KeyUsage::new()
            .critical()
            .key_cert_sign()
            .crl_sign()
            .digital_signature()
            .build()
            .map_err(ssl("key usage"))?;
        b.append_extension(ku).map_err(ssl("key usage"))?;
    }
    b.sign(signer, MessageDigest::sha256()).map_err(e)?;
    Ok(b.build())
}

/// `text` signed by `cert`/`key` as S/MIME (detached, TEXT), the `.p7s` form.
pub fn smime_sign(text: &str, cert: &X509, key: &PKey<Private>) -> Result<Vec<u8>, KeystoreError> {
    let flags = Pkcs7Flags::DETACHED | Pkcs7Flags::TEXT;
    let certs = Stack::new().map_err(ssl("S/MIME"))?;
    let p7 = Pkcs7::sign(cert, key, &certs, text.as_bytes(), flags).map_err(ssl("S/MIME"))?;
    p7.to_smime(text.as_bytes(), flags).map_err(ssl("S/MIME"))
}

/// `YYYY-MM-DDTHH:MM:SS` (UTC) of `t`, the validity format of permissions.
fn xsd_datetime(t: SystemTime) -> String {
    let secs = t.duration_since(UNIX_EPOCH).map_or(0, |d| d.as_secs());
    let (days, rem) = ((secs / 86_400) as i64, secs % 86_400);
    // days since 1970-01-01 to a civil date (H. Hinnant's algorithm)
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// sros2's default governance: no unauthenticated participants, join
/// access control, and discovery, liveliness, RTPS messages and the data of
/// every topic encrypted.
pub fn governance_xml() -> String {
    let (lo, hi) = DOMAINS;
    format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd">
  <domain_access_rules>
    <domain_rule>
      <domains>
        <id_range>
          <min>{lo}</min>
          <max>{hi}</max>
        </id_range>
      </domains>
      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
      <enable_join_access_control>true</enable_join_access_control>
      <discovery_protection_kind>ENCRYPT</discovery_protection_kind>
      <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>
      <rtps_protection_kind>ENCRYPT</rtps_protection_kind>
      <topic_access_rules>
        <topic_rule>
          <topic_expression>*</topic_expression>
          <enable_discovery_protection>true</enable_discovery_protection>
          <enable_liveliness_protection>true</enable_liveliness_protection>
          <enable_read_access_control>true</enable_read_access_control>
          <enable_write_access_control>true</enable_write_access_control>
          <metadata_protection_kind>ENCRYPT</metadata_protection_kind>
          <data_protection_kind>ENCRYPT</data_protection_kind>
        </topic_rule>
      </topic_access_rules>
    </domain_rule>
  </domain_access_rules>
</dds>
"#
    )
}

fn topics_xml(patterns: &[String]) -> String {
    let all: Vec<String> = if patterns.is_empty() {
        ["rt/*", "rq/*", "rr/*", "ros_discovery_info"]
            .iter()
            .map(|s| s.to_string())
            .collect()
    } else {
        let mut v: Vec<String> = patterns.iter().map(|p| dds_topic_pattern(p)).collect();
        for t in INFRASTRUCTURE_TOPICS {
            if !v.iter().any(|x| x == t) {
                v.push(t.to_string());
            }
        }
        v
    };
    all.iter()
        .map(|t| format!("            <topic>{}</topic>\n", xml_escape(t)))
        .collect()
}

/// The permissions of enclave `enclave` (its certificate's subject is
/// `CN=<enclave>`), valid from `from` for [`VALIDITY_DAYS`].
pub fn permissions_xml(enclave: &str, policy: &EnclavePolicy, from: SystemTime) -> String {
    let (lo, hi) = DOMAINS;
    let to = from + Duration::from_secs(u64::from(VALIDITY_DAYS) * 86_400);
    let e = xml_escape(enclave);
    format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_permissions.xsd">
  <permissions>
    <grant name="{e}">
      <subject_name>CN={e}</subject_name>
      <validity>
        <not_before>{}</not_before>
        <not_after>{}</not_after>
      </validity>
      <allow_rule>
        <domains>
          <id_range>
            <min>{lo}</min>
            <max>{hi}</max>
          </id_range>
        </domains>
        <publish>
          <topics>
{}          </topics>
        </publish>
        <subscribe>
          <topics>
{}          </topics>
        </subscribe>
      </allow_rule>
      <default>DENY</default>
    </grant>
  </permissions>
</dds>
"#,
        xsd_datetime(from),
        xsd_datetime(to),
        topics_xml(&policy.publish),
        topics_xml(&policy.subscribe),
    )
}

fn read_pem_cert(path: &Path) -> Result<X509, KeystoreError> {
    let pem = std::fs::read(path).map_err(io(path))?;
    X509::from_pem(&pem).map_err(ssl("reading the CA certificate"))
}

fn read_pem_key(path: &Path) -> Result<PKey<Private>, KeystoreError> {
    let pem = std::fs::read(path).map_err(io(path))?;
    PKey::private_key_from_pem(&pem).map_err(ssl("reading a private key"))
}

/// The CA of keystore `root`.
fn load_ca(root: &Path) -> Result<(X509, PKey<Private>), KeystoreError> {
    let cert = root.join("public/ca.cert.pem");
    let key = root.join("private/ca.key.pem");
    if !cert.is_file() || !key.is_file() {
        return Err(KeystoreError::NotAKeystore(root.to_path_buf()));
    }
    Ok((read_pem_cert(&cert)?, read_pem_key(&key)?))
}

/// Makes the keystore `root` (missing directories included): the CA (kept
/// if there is one) and the signed governance (rewritten).
pub fn create_keystore(root: &Path) -> Result<(), KeystoreError> {
    let (public, private, enclaves) = (
        root.join("public"),
        root.join("private"),
        root.join("enclaves"),
    );
    for d in [&public, &private, &enclaves] {
        mkdir(d)?;
    }
    let (cert, key) = match load_ca(root) {
        Ok(ca) => ca,
        Err(KeystoreError::NotAKeystore(_)) => {
            let key = new_key()?;
            let cert = certificate("sros2CA", &key, None)?;
            let key_pem = key.private_key_to_pem_pkcs8().map_err(ssl("CA key"))?;
            write_file(&private.join("ca.key.pem"), &key_pem, true)?;
            let cert_pem = cert.to_pem().map_err(ssl("CA certificate"))?;
            write_file(&public.join("ca.cert.pem"), &cert_pem, false)?;
            (cert, key)
        }
        Err(e) => return Err(e),
    };
    for role in ["identity_ca", "permissions_ca"] {
        symlink(
            Path::new("ca.cert.pem"),
            &public.join(format!("{role}.cert.pem")),
        )?;
        symlink(
            Path::new("ca.key.pem"),
            &private.join(format!("{role}.key.pem")),
        )?;
    }
    let gov = governance_xml();
    write_file(&enclaves.join("governance.xml"), gov.as_bytes(), false)?;
    let p7s = smime_sign(&gov, &cert, &key)?;
    write_file(&enclaves.join("governance.p7s"), &p7s, false)
}

/// Makes (or remakes) enclave `name` of keystore `root` with `policy`;
/// returns its directory. The enclave's key and certificate are kept if
/// they exist, the permissions are rewritten.
pub fn create_enclave(
    root: &Path,
    name: &str,
    policy: &EnclavePolicy,
) -> Result<PathBuf, KeystoreError> {
    let name = super::args::normalize_namespace(name).map_err(|e| KeystoreError::BadName {
        name: name.to_string(),
        why: e.to_string(),
    })?;
    let (ca_cert, ca_key) = load_ca(root)?;
    let gov = root.join("enclaves/governance.p7s");
    if !gov.is_file() {
        return Err(KeystoreError::NotAKeystore(root.to_path_buf()));
    }
    let dir = super::security::enclave_dir(root, &name);
    mkdir(&dir)?;
    let (cert_path, key_path) = (dir.join("cert.pem"), dir.join("key.pem"));
    if !(cert_path.is_file() && key_path.is_file()) {
        let key = new_key()?;
        let cert = certificate(&name, &key, Some((&ca_cert, &ca_key)))?;
        let key_pem = key.private_key_to_pem_pkcs8().map_err(ssl("enclave key"))?;
        write_file(&key_path, &key_pem, true)?;
        let cert_pem = cert.to_pem().map_err(ssl("enclave certificate"))?;
        write_file(&cert_path, &cert_pem, false)?;
    }
    // from KEYSTORE/enclaves/a/b back to KEYSTORE: one `..` per token, plus one
    let depth = name.split('/').filter(|t| !t.is_empty()).count();
    let up = PathBuf::from("../".repeat(depth + 1));
    for f in ["identity_ca.cert.pem", "permissions_ca.cert.pem"] {
        symlink(&up.join("public").join(f), &dir.join(f))?;
    }
    symlink(
        &up.join("enclaves/governance.p7s"),
        &dir.join("governance.p7s"),
    )?;
    let perms = permissions_xml(&name, policy, SystemTime::now());
    write_file(&dir.join("permissions.xml"), perms.as_bytes(), false)?;
    let p7s = smime_sign(&perms, &ca_cert, &ca_key)?;
    write_file(&dir.join("permissions.p7s"), &p7s, false)?;
    Ok(dir)
}

#[cfg(test)]
mod tests {
    use super::*;
    use openssl::x509::store::X509StoreBuilder;

    fn tmp(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("armangle-ks-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    /// The signed content of `p7s`, verified against `ca`.
    fn verify_smime(p7s: &[u8], ca: &X509) -> Vec<u8> {
        let (p7, content) = Pkcs7::from_smime(p7s).expect("S/MIME parses");
        let content = content.expect("detached content");
        let mut store = X509StoreBuilder::new().unwrap();
        store.add_cert(ca.clone()).unwrap();
        let store = store.build();
        let certs = Stack::new().unwrap();
        let mut out = Vec::new();
        p7.verify(
            &certs,
            &store,
            Some(&content),
            Some(&mut out),
            Pkcs7Flags::TEXT,
        )
        .expect("signature verifies against the CA");
        out
    }

    #[test]
    fn keystore_and_enclave_files() {
        let ks = tmp("files");
        create_keystore(&ks).unwrap();
        let dir = create_enclave(&ks, "/armangle_node", &EnclavePolicy::default()).unwrap();
        assert_eq!(dir, ks.join("enclaves/armangle_node"));
        for f in [
            "public/ca.cert.pem",
            "public/identity_ca.cert.pem",
            "public/permissions_ca.cert.pem",
            "private/ca.key.pem",
            "private/identity_ca.key.pem",
            "private/permissions_ca.key.pem",
            "enclaves/governance.xml",
            "enclaves/governance.p7s",
        ] {
            assert!(ks.join(f).is_file(), "{f}");
        }
        for f in crate::ros::security::ENCLAVE_FILES
            .iter()
            .chain(&["permissions.xml"])
        {
            assert!(dir.join(f).is_file(), "{f}");
        }
        let ca = read_pem_cert(&ks.join("public/permissions_ca.cert.pem")).unwrap();
        // the CA is self-signed, and signed the enclave's certificate
        let ca_key = ca.public_key().unwrap();
        assert!(ca.verify(&ca_key).unwrap());
        let cert = read_pem_cert(&dir.join("cert.pem")).unwrap();
        assert!(cert.verify(&ca_key).unwrap());
        let cn = cert
            .subject_name()
            .entries_by_nid(Nid::COMMONNAME)
            .next()
            .unwrap();
        assert_eq!(cn.data().to_string().unwrap(), "/armangle_node");
        // 10 years
        let days = ca.not_before().diff(ca.not_after()).unwrap().days;
        assert_eq!(days, VALIDITY_DAYS as i32);
        // prime256v1 keys, private files private
        for k in [ks.join("private/ca.key.pem"), dir.join("key.pem")] {
            let key = read_pem_key(&k).unwrap();
            let curve = key.ec_key().unwrap().group().curve_name();
            assert_eq!(curve, Some(Nid::X9_62_PRIME256V1), "{}", k.display());
            use std::os::unix::fs::PermissionsExt;
            let mode = std::fs::metadata(&k).unwrap().permissions().mode();
            assert_eq!(mode & 0o077, 0, "{}", k.display());
        }
        // both documents are signed by the permissions CA over the XML
        let lf = |b: Vec<u8>| String::from_utf8(b).unwrap().replace("\r\n", "\n");
        let gov = lf(verify_smime(
            &std::fs::read(dir.join("governance.p7s")).unwrap(),
            &ca,
        ));
        assert_eq!(gov, governance_xml());
        let perms = lf(verify_smime(
            &std::fs::read(dir.join("permissions.p7s")).unwrap(),
            &ca,
        ));
        assert_eq!(
            perms,
            std::fs::read_to_string(dir.join("permissions.xml")).unwrap()
        );
        assert!(perms.contains("<subject_name>CN=/armangle_node</subject_name>"));
        assert!(perms.contains("<topic>rt/*</topic>"));
        // a different CA does not verify them
        let other = certificate("other", &new_key().unwrap(), None).unwrap();
        let (p7, content) =
            Pkcs7::from_smime(&std::fs::read(dir.join("permissions.p7s")).unwrap()).unwrap();
        let mut store = X509StoreBuilder::new().unwrap();
        store.add_cert(other).unwrap();
        assert!(p7
            .verify(
                &Stack::new().unwrap(),
                &store.build(),
                content.as_deref(),
                None,
                Pkcs7Flags::TEXT
            )
            .is_err());
        // a second `create` keeps the CA
        let before = std::fs::read(ks.join("public/ca.cert.pem")).unwrap();
        create_keystore(&ks).unwrap();
        assert_eq!(
            before,
            std::fs::read(ks.join("public/ca.cert.pem")).unwrap()
        );
        std::fs::remove_dir_all(&ks).unwrap();
    }

    #[test]
    fn restricted_publish_and_errors() {
        let ks = tmp("restr");
        assert!(matches!(
            create_enclave(&ks, "/x", &EnclavePolicy::default()),
            Err(KeystoreError::NotAKeystore(_))
        ));
        create_keystore(&ks).unwrap();
        assert!(matches!(
            create_enclave(&ks, "/../x", &EnclavePolicy::default()),
            Err(KeystoreError::BadName { .. })
        ));
        let policy = EnclavePolicy {
            publish: vec!["/joint_states".into()],
            subscribe: vec![],
        };
        let dir = create_enclave(&ks, "/arm/sim", &policy).unwrap();
        // the links resolve from the nested directory
        assert!(dir.join("identity_ca.cert.pem").is_file());
        let perms = std::fs::read_to_string(dir.join("permissions.xml")).unwrap();
        let publish = &perms[perms.find("<publish>").unwrap()..perms.find("</publish>").unwrap()];
        assert!(
            publish.contains("<topic>rt/joint_states</topic>"),
            "{publish}"
        );
        assert!(
            publish.contains("<topic>ros_discovery_info</topic>"),
            "{publish}"
        );
        assert!(!publish.contains("<topic>rt/*</topic>"), "{publish}");
        let subscribe = &perms[perms.find("<subscribe>").unwrap()..];
        assert!(subscribe.contains("<topic>rt/*</topic>"), "{subscribe}");
        std::fs::remove_dir_all(&ks).unwrap();
    }

    #[test]
    fn datetimes() {
        assert_eq!(xsd_datetime(UNIX_EPOCH), "1970-01-01T00:00:00");
        let t = UNIX_EPOCH + Duration::from_secs(1_709_210_096); // a leap day
        assert_eq!(xsd_datetime(t), "2024-02-29T12:34:56");
        assert_eq!(dds_topic_pattern("/target_pose"), "rt/target_pose");
        assert_eq!(dds_topic_pattern("rq/*"), "rq/*");
    }

    /// RustDDS accepts a generated enclave: a secured context starts.
    #[test]
    fn rustdds_accepts_the_enclave() {
        let ks = tmp("dds");
        create_keystore(&ks).unwrap();
        let dir = create_enclave(&ks, "/armangle_test", &EnclavePolicy::default()).unwrap();
        let env = crate::ros::RosEnv {
            domain_id: 150 + (std::process::id() % 50) as u16,
            range: crate::ros::DiscoveryRange::Localhost,
        };
        let ctx = crate::ros::secured_context_for(env, &dir);
        assert!(ctx.is_ok(), "{:?}", ctx.err());
        drop(ctx);
        // and refuses a tampered permissions document
        let p7s = dir.join("permissions.p7s");
        let text = std::fs::read_to_string(&p7s).unwrap();
        std::fs::write(&p7s, text.replace("rt/*", "rt/x")).unwrap();
        assert!(crate::ros::secured_context_for(env, &dir).is_err());
        // which stops the process under Enforce and falls back under Permissive
        use crate::ros::security::{SecurityError, SecurityPlan, Strategy};
        let plan = |strategy| SecurityPlan::Enclave {
            name: "/armangle_test".into(),
            dir: dir.clone(),
            strategy,
        };
        match crate::ros::context_with_plan(env, &plan(Strategy::Enforce)) {
            Err(crate::ros::RosError::Security(SecurityError::Refused { enclave, .. })) => {
                assert_eq!(enclave, "/armangle_test")
            }
            Err(e) => panic!("{e}"),
            Ok(_) => panic!("a tampered enclave was accepted under Enforce"),
        }
        assert!(crate::ros::context_with_plan(env, &plan(Strategy::Permissive)).is_ok());
        std::fs::remove_dir_all(&ks).unwrap();
    }
}
