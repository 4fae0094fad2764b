//! Mission key material (issue 13): one CA per mission, one certificate per
//! agent whose common name names it, one read-only `observer` identity, and
//! the zenoh TLS + access-control configuration built from them.
//!
//! Files in a keys folder (names fixed, see [`KeyFiles::of`]):
//! `ca.pem`, `ca.key`, `agent-<i>.pem`, `agent-<i>.key`, `observer.pem`,
//! `observer.key`. Private keys are written mode 0600. Keys are ECDSA P-256
//! from the system's randomness (never seeded: deterministic keys would be
//! no keys); names, files and certificate fields are deterministic.

use crate::wire::Keys;
use crate::{AgentError, Result};
use rcgen::{
    BasicConstraints, CertificateParams, DistinguishedName, DnType, ExtendedKeyUsagePurpose, IsCa,
    KeyPair, KeyUsagePurpose,
};
use scenario::Scenario;
use std::path::{Path, PathBuf};

/// Who a certificate is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Identity {
    /// Agent `i` (may put on its own `state/i`, `plan/i`, declare `alive/i`).
    Agent(usize),
    /// A read-only listener (tests, dashboards): may only subscribe.
    Observer,
}

impl Identity {
    /// The certificate's common name: `cbba-<mission>-agent-<i>` or
    /// `cbba-<mission>-observer` (`<mission>` as in the key expressions).
    pub fn common_name(&self, keys: &Keys) -> String {
        match self {
            Identity::Agent(i) => format!("cbba-{}-agent-{i}", keys.mission),
            Identity::Observer => format!("cbba-{}-observer", keys.mission),
        }
    }

    fn stem(&self) -> String {
        match self {
            Identity::Agent(i) => format!("agent-{i}"),
            Identity::Observer => "observer".into(),
        }
    }
}

/// The three files one identity needs: the mission CA and its own
/// certificate and private key.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct KeyFiles {
    /// `ca.pem`: the mission's root, trusted for both directions of mTLS.
    pub ca: PathBuf,
    /// `<stem>.pem`: this identity's certificate (CN names it).
    pub cert: PathBuf,
    /// `<stem>.key`: its private key (PKCS#8 PEM, mode 0600).
    pub key: PathBuf,
}

impl KeyFiles {
    /// The file names of `who` in `dir` (nothing is read).
    pub fn of(dir: &Path, who: Identity) -> KeyFiles {
        let stem = who.stem();
        KeyFiles {
            ca: dir.join("ca.pem"),
            cert: dir.join(format!("{stem}.pem")),
            key: dir.join(format!("{stem}.key")),
        }
    }

    /// Reads the three files and checks that they are what `who` of
    /// `scenario`'s mission needs: PEM certificates that parse, the
    /// certificate's CN is [`Identity::common_name`], it was issued by the
    /// CA's subject, and the key is the certificate's. Each error names
    /// its file.
    pub fn load(dir: &Path, scenario: &Scenario, who: Identity) -> Result<KeyFiles> {
        let f = KeyFiles::of(dir, who);
        let keys = Keys::new(&scenario.mission.name);
        let ca = read(&f.ca)?;
        let ca = parse_cert(&f.ca, &ca)?;
        let cert = parse_cert(&f.cert, &read(&f.cert)?)?;
        let want = who.common_name(&keys);
        let cn = cert
            .cn
            .ok_or_else(|| bad(&f.cert, "certificate has no common name"))?;
        if cn != want {
            return Err(bad(
                &f.cert,
                &format!(
                    "certificate is for `{cn}`, not `{want}` (keys of another mission or agent? \
                     write them with `cbba-agent keys --config {} --out DIR`)",
                    scenario.source.display()
                ),
            ));
        }
        if cert.issuer != ca.subject {
            return Err(bad(
                &f.cert,
                &format!("not issued by the CA of {}", f.ca.display()),
            ));
        }
        let key = read(&f.key)?;
        let pair = KeyPair::from_pem(&key)
            .map_err(|e| bad(&f.key, &format!("not a PEM private key: {e}")))?;
        if pair.public_key_der() != cert.spki {
            return Err(bad(
                &f.key,
                &format!("is not the key of {}", f.cert.display()),
            ));
        }
        Ok(f)
    }
}

fn bad(path: &Path, message: &str) -> AgentError {
    AgentError::Keys {
        path: path.to_path_buf(),
        message: message.to_string(),
    }
}

fn read(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).map_err(|e| bad(path, &e.to_string()))
}

/// What [`KeyFiles::load`] checks of a certificate.
struct CertInfo {
    /// Subject common name.
    cn: Option<String>,
    /// Subject and issuer distinguished names, as text.
    subject: String,
    issuer: String,
    /// Subject public key info (DER), compared with the key file's.
    spki: Vec<u8>,
}

fn parse_cert(path: &Path, pem: &str) -> Result<CertInfo> {
    let (_, p) = x509_parser::pem::parse_x509_pem(pem.as_bytes())
        .map_err(|e| bad(path, &format!("not a PEM certificate: {e}")))?;
    let cert = p
        .parse_x509()
        .map_err(|e| bad(path, &format!("not an X.509 certificate: {e}")))?;
    let cn = cert
        .subject()
        .iter_common_name()
        .next()
        .and_then(|c| c.as_str().ok())
        .map(str::to_string);
    let info = CertInfo {
        cn,
        subject: cert.subject().to_string(),
        issuer: cert.issuer().to_string(),
        spki: cert.public_key().raw.to_vec(),
    };
    Ok(info)
}

/// Writes a fresh mission CA and a certificate + key for every agent of
/// `scenario` and for the observer into `dir` (created if missing; files
/// there are replaced). Returns the files written, in a stable order.
pub fn write_mission_keys(scenario: &Scenario, dir: &Path) -> Result<Vec<PathBuf>> {
    let keys = Keys::new(&scenario.mission.name);
    std::fs::create_dir_all(dir).map_err(|e| bad(dir, &format!("cannot create: {e}")))?;
    let gen = |e: rcgen::Error| bad(dir, &format!("key generation failed: {e}"));
    let ca_key = KeyPair::generate().map_err(gen)?;
    let mut p = CertificateParams::new(Vec::<String>::new()).map_err(gen)?;
    p.distinguished_name = DistinguishedName::new();
    p.distinguished_name
        .push(DnType::CommonName, format!("cbba-{}-ca", keys.mission));
    p.is_ca = IsCa::Ca(BasicConstraints::Constrained(0));
    p.key_usages = vec![
        KeyUsagePurpose::KeyCertSign,
        KeyUsagePurpose::CrlSign,
        KeyUsagePurpose::DigitalSignature,
    ];
    let ca = p.self_signed(&ca_key).map_err(gen)?;
    let mut written = Vec::new();
    let ca_files = KeyFiles::of(dir, Identity::Observer);
    write_file(&ca_files.ca, &ca.pem(), false)?;
    let ca_key_path = dir.join("ca.key");
    write_file(&ca_key_path, &ca_key.serialize_pem(), true)?;
    written.extend([ca_files.ca.clone(), ca_key_path]);
    let who = (0..scenario.agents.len())
        .map(Identity::Agent)
        .chain(std::iter::once(Identity::Observer));
    for w in who {
        let key = KeyPair::generate().map_err(gen)?;
        // SANs for the loopback endpoints, so rustls' name check stays on.
        let mut p = CertificateParams::new(vec!["127.0.0.1".to_string(), "localhost".to_string()])
            .map_err(gen)?;
        p.distinguished_name = DistinguishedName::new();
        p.distinguished_name
            .push(DnType::CommonName, w.common_name(&keys));
        p.is_ca = IsCa::ExplicitNoCa;
        p.key_usages = vec![KeyUsagePurpose::DigitalSignature];
        // Every peer is both a TLS server (it listens) and a client (it connects).
        p.extended_key_usages = vec![
            ExtendedKeyUsagePurpose::ServerAuth,
            ExtendedKeyUsagePurpose::ClientAuth,
        ];
        let cert = p.signed_by(&key, &ca, &ca_key).map_err(gen)?;
        let f = KeyFiles::of(dir, w);
        write_file(&f.cert, &cert.pem(), false)?;
        write_file(&f.key, &key.serialize_pem(), true)?;
        written.extend([f.cert, f.key]);
    }
    Ok(written)
}

/// Writes `text` to `path`; a private file is created with mode 0600 (and
/// set to it if it existed).
fn write_file(path: &Path, text: &str, private: bool) -> Result<()> {
    use std::io::Write;
    let mut o = std::fs::OpenOptions::new();
    o.write(true).create(true).truncate(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::{OpenOptionsExt, PermissionsExt};
        o.mode(if private { 0o600 } else { 0o644 });
        let mut f = o
            .open(path)
            .map_err(|e| bad(path, &format!("cannot write: {e}")))?;
        if private {
            f.set_permissions(std::fs::Permissions::from_mode(0o600))
                .map_err(|e| bad(path, &format!("cannot set mode 0600: {e}")))?;
        }
        f.write_all(text.as_bytes())
            .map_err(|e| bad(path, &format!("cannot write: {e}")))
    }
    #[cfg(not(unix))]
    {
        let _ = private;
        let mut f = o
            .open(path)
            .map_err(|e| bad(path, &format!("cannot write: {e}")))?;
        f.write_all(text.as_bytes())
            .map_err(|e| bad(path, &format!("cannot write: {e}")))
    }
}

/// Adds zenoh's TLS link settings for `files` to `c`: the mission CA as
/// the only root, the identity's certificate for listening and for
/// connecting, client authentication on, server name checked.
pub fn insert_tls(c: &mut zenoh::Config, files: &KeyFiles) -> std::result::Result<(), String> {
    let s = |p: &Path| serde_json::to_string(&p.display().to_string()).unwrap_or_default();
    for (k, v) in [
        ("transport/link/tls/root_ca_certificate", s(&files.ca)),
        ("transport/link/tls/listen_certificate", s(&files.cert)),
        ("transport/link/tls/listen_private_key", s(&files.key)),
        ("transport/link/tls/connect_certificate", s(&files.cert)),
        ("transport/link/tls/connect_private_key", s(&files.key)),
        ("transport/link/tls/enable_mtls", "true".into()),
        ("transport/link/tls/verify_name_on_connect", "true".into()),
    ] {
        c.insert_json5(k, &v)
            .map_err(|e| format!("{k} = {v}: {}", crate::transport::clean(e)))?;
    }
    Ok(())
}

/// Zenoh's access control for a mission of `n` agents, the same on every
/// agent (default deny): agent j's certificate may put on `state/j` and
/// `plan/j` and declare the token `alive/j`, nobody else may; every agent
/// and the observer may subscribe (data and liveliness) under
/// `cbba/<mission>/**` and be sent what is published there.
pub fn access_control(keys: &Keys, n: usize) -> serde_json::Value {
    use serde_json::json;
    let m = &keys.mission;
    let mut rules = vec![
        json!({"id": "listen", "permission": "allow", "flows": ["ingress", "egress"],
               "messages": ["declare_subscriber", "declare_liveliness_subscriber", "liveliness_query"],
               "key_exprs": [format!("cbba/{m}/**")]}),
        json!({"id": "deliver", "permission": "allow", "flows": ["egress"],
               "messages": ["put", "liveliness_token"],
               "key_exprs": [format!("cbba/{m}/**")]}),
    ];
    let mut subjects = Vec::new();
    let mut policies = Vec::new();
    let mut everyone = Vec::new();
    for j in 0..n {
        rules.push(
            json!({"id": format!("put-{j}"), "permission": "allow", "flows": ["ingress"],
            "messages": ["put"], "key_exprs": [keys.state(j), keys.plan(j)]}),
        );
        rules.push(
            json!({"id": format!("token-{j}"), "permission": "allow", "flows": ["ingress"],
            "messages": ["liveliness_token"], "key_exprs": [keys.alive(j)]}),
        );
        subjects.push(json!({"id": format!("agent-{j}"),
            "cert_common_names": [Identity::Agent(j).common_name(keys)]}));
        policies.push(json!({"id": format!("own-{j}"),
            "rules": [format!("put-{j}"), format!("token-{j}")],
            "subjects": [format!("agent-{j}")]}));
        everyone.push(format!("agent-{j}"));
    }
    subjects.push(json!({"id": "observer",
        "cert_common_names": [Identity::Observer.common_name(keys)]}));
    everyone.push("observer".into());
    policies.push(json!({"id": "team", "rules": ["listen", "deliver"], "subjects": everyone}));
    json!({
        "enabled": true,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    })
}
