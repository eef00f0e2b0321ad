//! Where a plant history is: a PostgreSQL connection URI as libpq reads it
//! (`postgresql://user@host:port/dbname?sslmode=verify-full`), with libpq's conventions for
//! what the URI leaves out (`PGUSER`, `PGHOST`, `PGPORT`, `PGDATABASE`, `PGSSLMODE`,
//! `PGSSLROOTCERT`, the password from `PGPASSWORD` or `~/.pgpass` / `PGPASSFILE`). A target is
//! only ever shown without its password ([`PlantTarget::shown`]).

use std::fmt;
use std::path::PathBuf;
use std::time::Duration;

/// How the connection is protected, as libpq's `sslmode` names it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SslMode {
    /// No TLS.
    Disable,
    /// TLS if the server offers it, unverified (libpq's default).
    Prefer,
    /// TLS always; the certificate is not checked (libpq: unless a root certificate is given,
    /// then as `verify-ca`).
    Require,
    /// TLS with a certificate signed by the trusted root.
    VerifyCa,
    /// As `verify-ca`, and the certificate names the host.
    VerifyFull,
}

impl SslMode {
    fn from_name(name: &str) -> Option<SslMode> {
        Some(match name {
            "disable" => SslMode::Disable,
            "prefer" => SslMode::Prefer,
            "require" => SslMode::Require,
            "verify-ca" => SslMode::VerifyCa,
            "verify-full" => SslMode::VerifyFull,
            _ => return None,
        })
    }

    pub fn name(self) -> &'static str {
        match self {
            SslMode::Disable => "disable",
            SslMode::Prefer => "prefer",
            SslMode::Require => "require",
            SslMode::VerifyCa => "verify-ca",
            SslMode::VerifyFull => "verify-full",
        }
    }
}

/// Which certificates sign a trusted server.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RootCertificate {
    /// The operating system's trusted roots (`sslrootcert=system`).
    System,
    /// Only this PEM file's certificates.
    File(PathBuf),
}

/// A plant history to connect to. Its `Debug` and `Display` never show the password.
#[derive(Clone, PartialEq, Eq)]
pub struct PlantTarget {
    pub host: String,
    pub port: u16,
    pub user: String,
    pub dbname: String,
    password: Option<String>,
    pub ssl_mode: SslMode,
    pub root: RootCertificate,
    /// How long connecting may take (`connect_timeout`, default 5 s).
    pub connect_timeout: Duration,
}

impl fmt::Debug for PlantTarget {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.shown())
    }
}

impl fmt::Display for PlantTarget {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.shown())
    }
}

/// Whether `--db`'s value names a plant history rather than a file.
pub fn is_uri(text: &str) -> bool {
    text.starts_with("postgresql://") || text.starts_with("postgres://")
}

/// Reads the process environment; a seam for the tests.
pub trait Environment {
    fn var(&self, name: &str) -> Option<String>;
}

/// The real environment.
pub struct ProcessEnvironment;

impl Environment for ProcessEnvironment {
    fn var(&self, name: &str) -> Option<String> {
        std::env::var(name).ok().filter(|v| !v.is_empty())
    }
}

/// Undoes the URI's percent-encoding.
fn decode(text: &str, what: &str) -> Result<String, String> {
    let bytes = text.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' {
            let hex = text
                .get(i + 1..i + 3)
                .and_then(|h| u8::from_str_radix(h, 16).ok())
                .ok_or_else(|| format!("the {what} has a broken %-escape"))?;
            out.push(hex);
            i += 3;
        } else {
            out.push(bytes[i]);
            i += 1;
        }
    }
    String::from_utf8(out).map_err(|_| format!("the {what} is not UTF-8 once decoded"))
}

/// Percent-encodes the characters a URI's user or database name cannot hold as they are.
fn encode(text: &str) -> String {
    let mut out = String::new();
    for b in text.bytes() {
        if b.is_ascii_alphanumeric() || b"-._~".contains(&b) {
            out.push(char::from(b));
        } else {
            out += &format!("%{b:02X}");
        }
    }
    out
}

impl PlantTarget {
    /// Reads a connection URI, filling what it leaves out from the environment and the
    /// password file as libpq does. The error says what is wrong without repeating a password.
    pub fn parse(uri: &str) -> Result<PlantTarget, String> {
        Self::parse_with(uri, &ProcessEnvironment)
    }

    pub fn parse_with(uri: &str, env: &dyn Environment) -> Result<PlantTarget, String> {
        let bad = |why: String| {
            format!(
                "--db {}: {why}; write it as postgresql://USER@HOST:PORT/DATABASE?sslmode=verify-full",
                redact(uri)
            )
        };
        let rest = uri
            .strip_prefix("postgresql://")
            .or_else(|| uri.strip_prefix("postgres://"))
            .ok_or_else(|| bad("a plant history's address starts with postgresql://".into()))?;
        let (rest, query) = match rest.split_once('?') {
            Some((r, q)) => (r, Some(q)),
            None => (rest, None),
        };
        let (authority, path) = match rest.split_once('/') {
            Some((a, p)) => (a, Some(p)),
            None => (rest, None),
        };
        let (userinfo, hostport) = match authority.rsplit_once('@') {
            Some((u, h)) => (Some(u), h),
            None => (None, authority),
        };
        let (user, password) = match userinfo {
            None => (None, None),
            Some(u) => match u.split_once(':') {
                Some((user, password)) => (
                    Some(decode(user, "user name").map_err(bad)?),
                    Some(decode(password, "password").map_err(bad)?),
                ),
                None => (Some(decode(u, "user name").map_err(bad)?), None),
            },
        };
        if hostport.contains(',') {
            return Err(bad(
                "several hosts are not supported: name the one server of the plant history".into(),
            ));
        }
        let (host, port) = if let Some(v6) = hostport.strip_prefix('[') {
            let (host, after) = v6
                .split_once(']')
                .ok_or_else(|| bad("an IPv6 address lacks its closing ]".into()))?;
            (host.to_owned(), after.strip_prefix(':'))
        } else {
            match hostport.rsplit_once(':') {
                Some((h, p)) => (decode(h, "host").map_err(bad)?, Some(p)),
                None => (decode(hostport, "host").map_err(bad)?, None),
            }
        };
        let port = match port.filter(|p| !p.is_empty()) {
            Some(p) => Some(
                p.parse::<u16>()
                    .ok()
                    .filter(|p| *p > 0)
                    .ok_or_else(|| bad(format!("the port `{p}` is not a number 1 to 65535")))?,
            ),
            None => None,
        };
        let dbname = match path.filter(|p| !p.is_empty()) {
            Some(p) => Some(decode(p, "database name").map_err(bad)?),
            None => None,
        };
        let mut ssl_mode = None;
        let mut root = None;
        let mut connect_timeout = None;
        for pair in query.unwrap_or("").split('&').filter(|p| !p.is_empty()) {
            let (key, value) = pair
                .split_once('=')
                .ok_or_else(|| bad(format!("the parameter `{pair}` has no value")))?;
            let value = decode(value, key).map_err(bad)?;
            match key {
                "sslmode" => ssl_mode = Some(value),
                "sslrootcert" => root = Some(value),
                "connect_timeout" => connect_timeout = Some(value),
                "password" => {
                    return Err(bad(
                        "a password in the address would be kept and shown with it: give it in PGPASSWORD or the password file (~/.pgpass)".into(),
                    ));
                }
                other => {
                    return Err(bad(format!(
                        "the parameter `{other}` is not one tcfcal reads (sslmode, sslrootcert, connect_timeout)"
                    )));
                }
            }
        }
        let user = user
            .filter(|u| !u.is_empty())
            .or_else(|| env.var("PGUSER"))
            .or_else(|| env.var("USER"))
            .or_else(|| env.var("USERNAME"))
            .ok_or_else(|| bad("no user name: write it before the @".into()))?;
        let host = Some(host)
            .filter(|h| !h.is_empty())
            .or_else(|| env.var("PGHOST"))
            .unwrap_or_else(|| "localhost".into());
        if host.starts_with('/') {
            return Err(bad(
                "a Unix socket folder is not supported: give the server's host name".into(),
            ));
        }
        let port = match port {
            Some(p) => p,
            None => match env.var("PGPORT") {
                Some(p) => p
                    .parse::<u16>()
                    .map_err(|_| bad(format!("PGPORT `{p}` is not a port number")))?,
                None => 5432,
            },
        };
        let dbname = dbname
            .or_else(|| env.var("PGDATABASE"))
            .unwrap_or_else(|| user.clone());
        let ssl_name = ssl_mode
            .or_else(|| env.var("PGSSLMODE"))
            .unwrap_or_else(|| "prefer".into());
        let ssl_mode = SslMode::from_name(&ssl_name).ok_or_else(|| {
            bad(format!(
                "sslmode `{ssl_name}` is not disable, prefer, require, verify-ca or verify-full"
            ))
        })?;
        let root = match root.or_else(|| env.var("PGSSLROOTCERT")) {
            Some(name) if name == "system" => RootCertificate::System,
            Some(path) => RootCertificate::File(PathBuf::from(path)),
            // libpq's default file, if there is one; else the system's roots.
            None => match home(env).map(|h| h.join(".postgresql").join("root.crt")) {
                Some(path) if path.is_file() => RootCertificate::File(path),
                _ => RootCertificate::System,
            },
        };
        let connect_timeout = match connect_timeout.or_else(|| env.var("PGCONNECT_TIMEOUT")) {
            Some(s) => {
                let seconds: u64 = s
                    .parse()
                    .ok()
                    .filter(|s| (1..=60).contains(s))
                    .ok_or_else(|| bad(format!("connect_timeout `{s}` is not 1 to 60 seconds")))?;
                Duration::from_secs(seconds)
            }
            None => Duration::from_secs(5),
        };
        let password = password
            .filter(|p| !p.is_empty())
            .or_else(|| env.var("PGPASSWORD"))
            .or_else(|| pgpass_password(env, &host, port, &dbname, &user));
        Ok(PlantTarget {
            host,
            port,
            user,
            dbname,
            password,
            ssl_mode,
            root,
            connect_timeout,
        })
    }

    pub fn password(&self) -> Option<&str> {
        self.password.as_deref()
    }

    /// The address as it may be shown, logged and saved: never with a password.
    pub fn shown(&self) -> String {
        let host = if self.host.contains(':') {
            format!("[{}]", self.host)
        } else {
            self.host.clone()
        };
        let mut text = format!(
            "postgresql://{}@{host}:{}/{}?sslmode={}",
            encode(&self.user),
            self.port,
            encode(&self.dbname),
            self.ssl_mode.name()
        );
        if let RootCertificate::File(path) = &self.root
            && !matches!(self.ssl_mode, SslMode::Disable | SslMode::Prefer)
        {
            text += &format!("&sslrootcert={}", encode(&path.display().to_string()));
        }
        text
    }
}

/// A URI as it may appear in a message: the password, if any (before the `@` or as a
/// `password=` parameter), replaced by `***`.
pub fn redact(uri: &str) -> String {
    let uri = redact_user_info(uri);
    match uri.split_once('?') {
        Some((head, query)) => {
            let query: Vec<String> = query
                .split('&')
                .map(|pair| match pair.split_once('=') {
                    Some(("password", _)) => "password=***".to_owned(),
                    _ => pair.to_owned(),
                })
                .collect();
            format!("{head}?{}", query.join("&"))
        }
        None => uri,
    }
}

fn redact_user_info(uri: &str) -> String {
    let Some(scheme_end) = uri.find("://") else {
        return uri.to_owned();
    };
    let after = &uri[scheme_end + 3..];
    let authority_end = after.find(['/', '?']).unwrap_or(after.len());
    let authority = &after[..authority_end];
    let Some(at) = authority.rfind('@') else {
        return uri.to_owned();
    };
    match authority[..at].split_once(':') {
        Some((user, _)) => format!("{}{user}:***{}", &uri[..scheme_end + 3], &after[at..]),
        None => uri.to_owned(),
    }
}

fn home(env: &dyn Environment) -> Option<PathBuf> {
    if cfg!(windows) {
        env.var("APPDATA")
            .map(|a| PathBuf::from(a).join("postgresql"))
    } else {
        env.var("HOME").map(PathBuf::from)
    }
}

/// The password for this connection from the password file, as libpq reads it: lines
/// `host:port:database:user:password`, `*` matching anything, `\` escaping `:` and `\`, the
/// first matching line winning. On Unix a file that others may read is ignored, as libpq
/// does.
fn pgpass_password(
    env: &dyn Environment,
    host: &str,
    port: u16,
    dbname: &str,
    user: &str,
) -> Option<String> {
    let path = match env.var("PGPASSFILE") {
        Some(p) => PathBuf::from(p),
        None if cfg!(windows) => home(env)?.join("pgpass.conf"),
        None => home(env)?.join(".pgpass"),
    };
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let mode = std::fs::metadata(&path).ok()?.permissions().mode();
        if mode & 0o077 != 0 {
            return None;
        }
    }
    let text = std::fs::read_to_string(&path).ok()?;
    let port = port.to_string();
    text.lines()
        .filter(|l| !l.trim_start().starts_with('#'))
        .find_map(|line| {
            let fields = split_pgpass(line);
            let [h, p, d, u, password] = fields.as_slice() else {
                return None;
            };
            let matches = |field: &str, value: &str| field == "*" || field == value;
            (matches(h, host) && matches(p, &port) && matches(d, dbname) && matches(u, user))
                .then(|| password.clone())
        })
}

fn split_pgpass(line: &str) -> Vec<String> {
    let mut fields = vec![String::new()];
    let mut chars = line.chars();
    while let Some(c) = chars.next() {
        match c {
            '\\' => {
                if let (Some(next), Some(last)) = (chars.next(), fields.last_mut()) {
                    last.push(next);
                }
            }
            // The fifth field, the password, keeps its colons.
            ':' if fields.len() < 5 => fields.push(String::new()),
            c => {
                if let Some(last) = fields.last_mut() {
                    last.push(c);
                }
            }
        }
    }
    fields
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashMap;

    struct Env(HashMap<&'static str, String>);
    impl Environment for Env {
        fn var(&self, name: &str) -> Option<String> {
            self.0.get(name).cloned()
        }
    }
    fn env(pairs: &[(&'static str, &str)]) -> Env {
        Env(pairs.iter().map(|(k, v)| (*k, v.to_string())).collect())
    }

    #[test]
    fn a_full_uri_is_read_and_shown_without_its_password() {
        let t = PlantTarget::parse_with(
            "postgresql://alice:s3cr%3At@db.plant.local:6543/line%203?sslmode=verify-full&sslrootcert=/etc/ca.pem",
            &env(&[]),
        )
        .unwrap();
        assert_eq!(t.user, "alice");
        assert_eq!(t.password(), Some("s3cr:t"));
        assert_eq!(t.host, "db.plant.local");
        assert_eq!(t.port, 6543);
        assert_eq!(t.dbname, "line 3");
        assert_eq!(t.ssl_mode, SslMode::VerifyFull);
        assert_eq!(t.root, RootCertificate::File("/etc/ca.pem".into()));
        for shown in [t.shown(), format!("{t}"), format!("{t:?}")] {
            assert!(!shown.contains("s3cr"), "{shown}");
        }
        assert_eq!(
            t.shown(),
            "postgresql://alice@db.plant.local:6543/line%203?sslmode=verify-full&sslrootcert=%2Fetc%2Fca.pem"
        );
    }

    #[test]
    fn what_the_uri_leaves_out_comes_from_libpq_s_variables() {
        let t = PlantTarget::parse_with(
            "postgresql://",
            &env(&[
                ("PGUSER", "bob"),
                ("PGHOST", "10.1.2.3"),
                ("PGPORT", "5433"),
                ("PGDATABASE", "plant"),
                ("PGPASSWORD", "pw"),
                ("PGSSLMODE", "require"),
            ]),
        )
        .unwrap();
        assert_eq!(
            (t.user.as_str(), t.host.as_str(), t.port, t.dbname.as_str()),
            ("bob", "10.1.2.3", 5433, "plant")
        );
        assert_eq!(t.password(), Some("pw"));
        assert_eq!(t.ssl_mode, SslMode::Require);
        // libpq's defaults: port 5432, the database named as the user, sslmode prefer.
        let t = PlantTarget::parse_with("postgresql://carol@[::1]", &env(&[])).unwrap();
        assert_eq!((t.host.as_str(), t.port), ("::1", 5432));
        assert_eq!(t.dbname, "carol");
        assert_eq!(t.ssl_mode, SslMode::Prefer);
        assert_eq!(
            t.shown(),
            "postgresql://carol@[::1]:5432/carol?sslmode=prefer"
        );
    }

    #[test]
    fn the_password_file_is_read_as_libpq_reads_it() {
        let dir = std::env::temp_dir().join(format!("tcfcal-pgpass-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("pgpass");
        std::fs::write(
            &file,
            "# comment\nother:*:*:*:no\ndb:*:plant:alice:a\\:b:c\n*:*:*:*:fallback\n",
        )
        .unwrap();
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            std::fs::set_permissions(&file, std::fs::Permissions::from_mode(0o600)).unwrap();
        }
        let e = env(&[("PGPASSFILE", file.to_str().unwrap())]);
        let t = PlantTarget::parse_with("postgresql://alice@db/plant", &e).unwrap();
        assert_eq!(t.password(), Some("a:b:c"));
        let t = PlantTarget::parse_with("postgresql://bob@db/plant", &e).unwrap();
        assert_eq!(t.password(), Some("fallback"));
        #[cfg(unix)]
        {
            // Readable by others: ignored, as libpq ignores it.
            use std::os::unix::fs::PermissionsExt;
            std::fs::set_permissions(&file, std::fs::Permissions::from_mode(0o644)).unwrap();
            let t = PlantTarget::parse_with("postgresql://alice@db/plant", &e).unwrap();
            assert_eq!(t.password(), None);
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn bad_uris_are_refused_without_their_password() {
        for (uri, says) in [
            ("postgresql://a:hunter2@h:99999/d", "port `99999`"),
            (
                "postgresql://a:hunter2@h/d?sslmode=allow",
                "sslmode `allow`",
            ),
            (
                "postgresql://a:hunter2@h/d?application_name=x",
                "`application_name`",
            ),
            ("postgresql://a@h/d?password=hunter2", "PGPASSWORD"),
            ("postgresql://a:hunter2@h1,h2/d", "several hosts"),
            (
                "postgresql://a:hunter2@h/d?connect_timeout=0",
                "connect_timeout",
            ),
        ] {
            let e = PlantTarget::parse_with(uri, &env(&[])).unwrap_err();
            assert!(e.contains(says), "{uri}: {e}");
            assert!(!e.contains("hunter2"), "{e}");
        }
    }

    #[test]
    fn redact_hides_only_the_password() {
        assert_eq!(
            redact("postgresql://a:pw@h:1/d?x=y"),
            "postgresql://a:***@h:1/d?x=y"
        );
        assert_eq!(redact("postgresql://a@h/d"), "postgresql://a@h/d");
        assert!(is_uri("postgres://h") && !is_uri("/tmp/postgresql://x"));
    }
}
