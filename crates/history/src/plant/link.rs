//! The connection to a plant history's server, every call bounded in time.
//!
//! rust-postgres's blocking `postgres` crate has no deadline for a call once connected (its
//! issue #869, open), and dropping its client after a stalled network blocks until the
//! socket dies (issue #755): a laptop behind a switch that stops forwarding would hang with
//! a run in hand. So tcfcal drives the same project's `tokio-postgres` on a private
//! one-thread runtime and puts a deadline on each call; a call past its deadline drops the
//! connection (its socket is closed at once) and the link is gone. Callers see a blocking
//! API, as the worker-thread design wants.

use std::time::Duration;

use super::target::{PlantTarget, RootCertificate, SslMode};

/// How long one call (a query, a run sent with its trace) may take before the link is given
/// up: twice the connect timeout (10 s by default), so one setting, `connect_timeout`, says
/// how patient tcfcal is with the network.
pub fn call_deadline(target: &PlantTarget) -> Duration {
    target.connect_timeout * 2
}

/// Why the server could not be used, in the words a technician needs.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LinkError {
    /// Nothing answers at the address, the link broke or stalled: a run waits on the laptop.
    Unreachable(String),
    /// The server refused the user or the password.
    Authentication(String),
    /// The server has no database of that name.
    NoDatabase(String),
    /// The certificate or the TLS handshake was refused.
    Tls(String),
    /// The server answered with an error.
    Server { code: String, message: String },
}

impl std::fmt::Display for LinkError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LinkError::Unreachable(why)
            | LinkError::Authentication(why)
            | LinkError::NoDatabase(why)
            | LinkError::Tls(why) => f.write_str(why),
            LinkError::Server { code, message } => write!(f, "{message} (SQLSTATE {code})"),
        }
    }
}

/// One line naming the innermost cause (tokio-postgres nests io and TLS errors).
fn causes(error: &(dyn std::error::Error + 'static)) -> String {
    let mut text = error.to_string();
    let mut source = error.source();
    while let Some(s) = source {
        let more = s.to_string();
        if !text.contains(&more) {
            text += &format!(": {more}");
        }
        source = s.source();
    }
    text
}

fn classify(target: &PlantTarget, error: &tokio_postgres::Error) -> LinkError {
    use tokio_postgres::error::SqlState;
    if let Some(db) = error.as_db_error() {
        let code = db.code().clone();
        if code == SqlState::INVALID_PASSWORD
            || code == SqlState::INVALID_AUTHORIZATION_SPECIFICATION
        {
            return LinkError::Authentication(format!(
                "the server refused user {} ({}): check the user name and the password (PGPASSWORD or ~/.pgpass), and that pg_hba.conf lets this user in from here",
                target.user,
                db.message()
            ));
        }
        if code == SqlState::INVALID_CATALOG_NAME {
            return LinkError::NoDatabase(format!(
                "the server has no database {}: check the name in the address, or ask the administrator to create it (docs/plant-history.md)",
                target.dbname
            ));
        }
        if code == SqlState::TOO_MANY_CONNECTIONS
            || code == SqlState::CANNOT_CONNECT_NOW
            || code == SqlState::ADMIN_SHUTDOWN
            || code == SqlState::CRASH_SHUTDOWN
        {
            return LinkError::Unreachable(format!(
                "the server at {}:{} is not taking connections now ({})",
                target.host,
                target.port,
                db.message()
            ));
        }
        return LinkError::Server {
            code: code.code().to_owned(),
            message: db.message().to_owned(),
        };
    }
    let text = causes(error);
    let lower = text.to_lowercase();
    if lower.contains("password missing") {
        return LinkError::Authentication(format!(
            "the server asks user {} for a password and none was given: set PGPASSWORD or add a line to ~/.pgpass (PGPASSFILE)",
            target.user
        ));
    }
    if lower.contains("tls") || lower.contains("certificate") || lower.contains("ssl") {
        return LinkError::Tls(format!(
            "the TLS connection to {}:{} failed ({text}): with sslmode={}, check the server's certificate and the root certificate (sslrootcert)",
            target.host,
            target.port,
            target.ssl_mode.name()
        ));
    }
    LinkError::Unreachable(format!(
        "no plant history answers at {}:{} ({text}): check the address, that the server runs and that the network reaches it",
        target.host, target.port
    ))
}

/// An open connection; gone after any call that failed for the link's sake.
pub struct Link {
    runtime: tokio::runtime::Runtime,
    client: tokio_postgres::Client,
    target: PlantTarget,
}

impl Link {
    /// Connects, bounded by the target's connect timeout (TLS and authentication included).
    pub fn connect(target: &PlantTarget) -> Result<Link, LinkError> {
        let runtime = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .map_err(|e| LinkError::Unreachable(format!("no network runtime: {e}")))?;
        let mut config = tokio_postgres::Config::new();
        config
            .host(&target.host)
            .port(target.port)
            .user(&target.user)
            .dbname(&target.dbname)
            .application_name(crate::software_version())
            .connect_timeout(target.connect_timeout)
            .keepalives(true)
            .keepalives_idle(Duration::from_secs(30))
            .ssl_mode(match target.ssl_mode {
                SslMode::Disable => tokio_postgres::config::SslMode::Disable,
                SslMode::Prefer => tokio_postgres::config::SslMode::Prefer,
                _ => tokio_postgres::config::SslMode::Require,
            });
        if let Some(password) = target.password() {
            config.password(password);
        }
        let tls = tls_connector(target)?;
        let deadline = target.connect_timeout + Duration::from_secs(1);
        let connected =
            runtime.block_on(async { tokio::time::timeout(deadline, config.connect(tls)).await });
        let (client, connection) = match connected {
            Ok(Ok(pair)) => pair,
            Ok(Err(e)) => return Err(classify(target, &e)),
            Err(_) => {
                return Err(LinkError::Unreachable(format!(
                    "the server at {}:{} did not answer within {} s: check the network (a firewall or a proxy that stalls)",
                    target.host,
                    target.port,
                    deadline.as_secs()
                )));
            }
        };
        // Polled whenever a call runs on this thread; dropped with the runtime.
        runtime.spawn(connection);
        Ok(Link {
            runtime,
            client,
            target: target.clone(),
        })
    }

    pub fn target(&self) -> &PlantTarget {
        &self.target
    }

    /// Runs one call under [`call_deadline`]. A call that fails for the link's sake (the
    /// deadline, a closed connection) leaves the link unusable: drop it and reconnect.
    pub fn call<T>(
        &mut self,
        call: impl AsyncFnOnce(&mut tokio_postgres::Client) -> Result<T, tokio_postgres::Error>,
    ) -> Result<T, LinkError> {
        self.call_sending(0, call)
    }

    /// As [`Link::call`] for a call that sends `bytes` (a run's trace): the deadline grows by
    /// one second per 256 kB, so a slow but moving network is not taken for a stalled one.
    pub fn call_sending<T>(
        &mut self,
        bytes: usize,
        call: impl AsyncFnOnce(&mut tokio_postgres::Client) -> Result<T, tokio_postgres::Error>,
    ) -> Result<T, LinkError> {
        let Link {
            runtime,
            client,
            target,
        } = self;
        let deadline =
            call_deadline(target) + Duration::from_secs_f64(bytes as f64 / (256.0 * 1024.0));
        let outcome =
            runtime.block_on(async { tokio::time::timeout(deadline, call(client)).await });
        match outcome {
            Ok(Ok(value)) => Ok(value),
            Ok(Err(e)) if e.is_closed() || e.as_db_error().is_none() && !is_data_error(&e) => {
                Err(LinkError::Unreachable(format!(
                    "the link to the plant history at {}:{} broke ({})",
                    target.host,
                    target.port,
                    causes(&e)
                )))
            }
            Ok(Err(e)) => Err(classify(target, &e)),
            Err(_) => Err(LinkError::Unreachable(format!(
                "the plant history at {}:{} stopped answering for {} s (a stalled network?)",
                target.host,
                target.port,
                deadline.as_secs()
            ))),
        }
    }

    /// Whether the connection is still open (false after the server closed it).
    pub fn is_open(&self) -> bool {
        !self.client.is_closed()
    }
}

/// A conversion error (a column of an unexpected type), not the link's fault.
fn is_data_error(e: &tokio_postgres::Error) -> bool {
    let text = e.to_string();
    text.contains("error deserializing")
        || text.contains("error serializing")
        || text.contains("invalid column")
        || text.contains("unexpected number of rows")
}

/// The TLS settings `sslmode` asks for, on the platform's own TLS library (OpenSSL on
/// Linux, SChannel on Windows, Secure Transport on macOS).
fn tls_connector(target: &PlantTarget) -> Result<postgres_native_tls::MakeTlsConnector, LinkError> {
    let mut builder = native_tls::TlsConnector::builder();
    let verify = match target.ssl_mode {
        SslMode::Disable | SslMode::Prefer => false,
        // libpq: `require` with a root certificate file given verifies as `verify-ca`.
        SslMode::Require => matches!(target.root, RootCertificate::File(_)),
        SslMode::VerifyCa | SslMode::VerifyFull => true,
    };
    if verify {
        if let RootCertificate::File(path) = &target.root {
            let pem = std::fs::read(path).map_err(|e| {
                LinkError::Tls(format!(
                    "the root certificate {} (sslrootcert) cannot be read: {e}",
                    path.display()
                ))
            })?;
            let certificates = pem_certificates(&pem);
            if certificates.is_empty() {
                return Err(LinkError::Tls(format!(
                    "the root certificate {} (sslrootcert) holds no PEM certificate",
                    path.display()
                )));
            }
            for der in certificates {
                let certificate = native_tls::Certificate::from_pem(&der).map_err(|e| {
                    LinkError::Tls(format!(
                        "the root certificate {} (sslrootcert) is not a certificate: {e}",
                        path.display()
                    ))
                })?;
                builder.add_root_certificate(certificate);
            }
            builder.disable_built_in_roots(true);
        }
        builder.danger_accept_invalid_hostnames(target.ssl_mode != SslMode::VerifyFull);
    } else {
        builder
            .danger_accept_invalid_certs(true)
            .danger_accept_invalid_hostnames(true);
    }
    let connector = builder
        .build()
        .map_err(|e| LinkError::Tls(format!("the TLS library cannot be set up: {e}")))?;
    Ok(postgres_native_tls::MakeTlsConnector::new(connector))
}

/// Each `BEGIN CERTIFICATE` block of a PEM file, as its own PEM text.
fn pem_certificates(pem: &[u8]) -> Vec<Vec<u8>> {
    const BEGIN: &str = "-----BEGIN CERTIFICATE-----";
    const END: &str = "-----END CERTIFICATE-----";
    let text = String::from_utf8_lossy(pem);
    let mut out = Vec::new();
    let mut rest = text.as_ref();
    while let Some(start) = rest.find(BEGIN) {
        let Some(end) = rest[start..].find(END) else {
            break;
        };
        let stop = start + end + END.len();
        out.push(rest.as_bytes()[start..stop].to_vec());
        rest = &rest[stop..];
    }
    out
}
