//! A site's TLS credentials, found in one folder by name and checked before zenoh starts: zenoh
//! itself only reports a bad file as a failed handshake, at log level, long after the start, and
//! never names the file.

use std::path::{Path, PathBuf};

use anyhow::{Result, bail};
use rustls::pki_types::pem::PemObject;
use rustls::pki_types::{CertificateDer, PrivateKeyDer, UnixTime};

/// How to make the credentials folder with `openssl` (shown by `teleop site --help`).
pub const HOW_TO_MAKE: &str = r#"# In an empty folder: a throw-away CA, then each site's key and certificate
# signed by it, named by the site's address (IP:a.b.c.d or DNS:name); all valid 1 year.
openssl req -x509 -newkey ec -pkeyopt ec_paramgen_curve:P-256 -nodes -days 365 \
    -subj /CN=teleop-ca -keyout ca.key -out ca.pem
site() {
    openssl req -new -newkey ec -pkeyopt ec_paramgen_curve:P-256 -nodes \
        -subj "/CN=$1" -keyout "$1.key" -out "$1.csr"
    printf 'subjectAltName=%s\n' "$2" > "$1.ext"
    openssl x509 -req -in "$1.csr" -CA ca.pem -CAkey ca.key -CAcreateserial -days 365 \
        -extfile "$1.ext" -out "$1.pem"
}
site master IP:10.0.0.1
site slave IP:10.0.0.2
rm ca.key ca.srl master.csr master.ext slave.csr slave.ext
# Then copy ca.pem, master.pem and master.key to the master's folder, and
# ca.pem, slave.pem and slave.key to the slave's.
"#;

/// TLS credentials of one site: the CA both sites trust, and this site's certificate and key
/// (PEM files). Both peers present theirs (mutual TLS).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Credentials {
    /// The certificate authority's certificate.
    pub ca: PathBuf,
    /// This site's certificate, signed by the CA.
    pub cert: PathBuf,
    /// This site's private key.
    pub key: PathBuf,
}

impl Credentials {
    /// The credentials of `site_name` ("master" or "slave") in `dir`: `ca.pem`, `<site>.pem` and
    /// `<site>.key`, each read and checked (PEM of the right kind, the certificate signed by the
    /// CA, valid now, usable by both ends of a link, and matching the key).
    pub fn from_dir(dir: &Path, site_name: &str) -> Result<Credentials> {
        let credentials = Credentials {
            ca: dir.join("ca.pem"),
            cert: dir.join(format!("{site_name}.pem")),
            key: dir.join(format!("{site_name}.key")),
        };
        credentials.check()?;
        Ok(credentials)
    }

    /// Checks the three files, the first fault found named with its file.
    pub fn check(&self) -> Result<()> {
        let ca = certificate(&self.ca)?;
        let cert = certificate(&self.cert)?;
        let key = private_key(&self.key)?;
        let fail = |file: &Path, why: String| -> Result<()> {
            bail!("TLS credential {}: {why}", file.display())
        };

        let anchors = match webpki::anchor_from_trusted_cert(&ca) {
            Ok(a) => [a],
            Err(e) => return fail(&self.ca, format!("not a usable CA certificate ({e:?})")),
        };
        let end_entity = match webpki::EndEntityCert::try_from(&cert) {
            Ok(c) => c,
            Err(e) => return fail(&self.cert, format!("not a usable certificate ({e:?})")),
        };
        // The same certificate serves the listening end (server) and the connecting end
        // (client) of the link, so an extended key usage limited to one of them would fail half
        // the handshakes.
        for (usage, end) in [
            (webpki::KeyUsage::server_auth(), "listening"),
            (webpki::KeyUsage::client_auth(), "connecting"),
        ] {
            if let Err(e) = end_entity.verify_for_usage(
                webpki::ALL_VERIFICATION_ALGS,
                &anchors,
                &[],
                UnixTime::now(),
                usage,
                None,
                None,
            ) {
                let why = match e {
                    // The second when the CA's name is right but its key is not (two
                    // throw-away CAs made with HOW_TO_MAKE have the same name).
                    webpki::Error::UnknownIssuer | webpki::Error::InvalidSignatureForPublicKey => {
                        format!("not signed by the CA of {}", self.ca.display())
                    }
                    webpki::Error::CertExpired { .. } => "expired".to_string(),
                    webpki::Error::CertNotValidYet { .. } => "not valid yet".to_string(),
                    webpki::Error::CaUsedAsEndEntity => {
                        "a CA certificate, not a site's (basicConstraints CA:TRUE)".to_string()
                    }
                    webpki::Error::RequiredEkuNotFoundContext(_) => {
                        format!("its extendedKeyUsage does not allow the {end} end of a link")
                    }
                    other => format!("not accepted under the CA ({other:?})"),
                };
                return fail(&self.cert, why);
            }
        }

        let signing_key = match rustls::crypto::ring::sign::any_supported_type(&key) {
            Ok(k) => k,
            Err(e) => return fail(&self.key, format!("not a usable private key ({e})")),
        };
        if rustls::sign::CertifiedKey::new(vec![cert], signing_key)
            .keys_match()
            .is_err()
        {
            return fail(
                &self.key,
                format!("not the key of the certificate {}", self.cert.display()),
            );
        }
        Ok(())
    }
}

/// The file's bytes, or an error naming it.
fn read(file: &Path) -> Result<Vec<u8>> {
    std::fs::read(file)
        .map_err(|e| anyhow::anyhow!("TLS credential {}: cannot read it ({e})", file.display()))
}

/// The first certificate in the PEM file `file`.
fn certificate(file: &Path) -> Result<CertificateDer<'static>> {
    let bytes = read(file)?;
    match CertificateDer::from_pem_slice(&bytes) {
        Ok(c) => Ok(c),
        Err(e) => bail!(
            "TLS credential {}: {}",
            file.display(),
            no_pem("certificate", &bytes, e)
        ),
    }
}

/// The first private key in the PEM file `file`.
fn private_key(file: &Path) -> Result<PrivateKeyDer<'static>> {
    let bytes = read(file)?;
    match PrivateKeyDer::from_pem_slice(&bytes) {
        Ok(k) => Ok(k),
        Err(e) => bail!(
            "TLS credential {}: {}",
            file.display(),
            no_pem("private key", &bytes, e)
        ),
    }
}

/// Why `bytes` gave no `wanted`: swapped files are the likely mistake, so name what is there.
fn no_pem(wanted: &str, bytes: &[u8], e: rustls::pki_types::pem::Error) -> String {
    if !matches!(e, rustls::pki_types::pem::Error::NoItemsFound) {
        return format!("not PEM ({e})");
    }
    let found = if CertificateDer::from_pem_slice(bytes).is_ok() {
        Some("a certificate")
    } else if PrivateKeyDer::from_pem_slice(bytes).is_ok() {
        Some("a private key")
    } else {
        None
    };
    match found {
        Some(other) => format!("holds {other}, not a {wanted}"),
        None => format!("holds no PEM {wanted}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // Only the PEM labels matter to these faults; real credentials are checked in tests/tls.rs.
    const CERT: &str = "-----BEGIN CERTIFICATE-----\nMAo=\n-----END CERTIFICATE-----\n";
    const KEY: &str = "-----BEGIN PRIVATE KEY-----\nMAo=\n-----END PRIVATE KEY-----\n";

    fn folder(files: &[(&str, &str)]) -> tempfile::TempDir {
        let dir = tempfile::tempdir().unwrap();
        for (name, text) in files {
            std::fs::write(dir.path().join(name), text).unwrap();
        }
        dir
    }

    fn error(dir: &tempfile::TempDir) -> String {
        let e = Credentials::from_dir(dir.path(), "master").unwrap_err();
        format!("{e:#}")
    }

    #[test]
    fn a_missing_file_is_named() {
        let dir = folder(&[("ca.pem", CERT), ("master.key", KEY)]);
        let e = error(&dir);
        assert!(e.contains("master.pem"), "{e}");
        assert!(e.contains("cannot read"), "{e}");
        assert_eq!(e.lines().count(), 1, "{e}");
    }

    #[test]
    fn a_key_where_a_certificate_should_be_is_named() {
        let dir = folder(&[("ca.pem", CERT), ("master.pem", KEY), ("master.key", KEY)]);
        let e = error(&dir);
        assert!(e.contains("master.pem"), "{e}");
        assert!(e.contains("holds a private key, not a certificate"), "{e}");
    }

    #[test]
    fn a_certificate_where_the_key_should_be_is_named() {
        let dir = folder(&[("ca.pem", CERT), ("master.pem", CERT), ("master.key", CERT)]);
        let e = error(&dir);
        assert!(e.contains("master.key"), "{e}");
        assert!(e.contains("holds a certificate, not a private key"), "{e}");
    }

    #[test]
    fn text_that_is_not_pem_is_named() {
        let dir = folder(&[
            ("ca.pem", "hello\n"),
            ("master.pem", CERT),
            ("master.key", KEY),
        ]);
        let e = error(&dir);
        assert!(e.contains("ca.pem"), "{e}");
        assert!(e.contains("holds no PEM certificate"), "{e}");
    }

    #[test]
    fn a_certificate_that_is_not_der_is_named() {
        let dir = folder(&[("ca.pem", CERT), ("master.pem", CERT), ("master.key", KEY)]);
        let e = error(&dir);
        assert!(e.contains("ca.pem"), "{e}");
        assert!(e.contains("not a usable CA certificate"), "{e}");
    }
}
