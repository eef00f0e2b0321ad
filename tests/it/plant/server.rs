//! A throwaway PostgreSQL 15 for the tests: `initdb` in a temporary folder (scram-sha-256 for
//! every connection, so a wrong password is refused as on a plant's server), `pg_ctl start`
//! on a free port of 127.0.0.1, stopped when the test process ends (a small watcher process
//! stops it even after a crash). One server per test process, shared by its tests, each of
//! which makes its own database. The server binaries: `TCFCAL_PG_BIN`, else
//! `/usr/lib/postgresql/15/bin` (Debian's postgresql-15; `.ci/run` installs it).

use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::sync::OnceLock;
use std::sync::atomic::{AtomicU32, Ordering};

/// The superuser of the test servers, and its password.
pub const ADMIN: &str = "tcfcal_admin";
pub const ADMIN_PASSWORD: &str = "admin-secret";

pub struct Server {
    pub port: u16,
    folder: PathBuf,
    bin: PathBuf,
    as_postgres: bool,
}

fn bin_dir() -> PathBuf {
    if let Some(dir) = std::env::var_os("TCFCAL_PG_BIN") {
        return PathBuf::from(dir);
    }
    let debian = PathBuf::from("/usr/lib/postgresql/15/bin");
    if debian.join("postgres").is_file() {
        return debian;
    }
    panic!(
        "the tests of the plant history need PostgreSQL 15's server binaries: install Debian's postgresql-15 (README, \"Tests\"), or name their folder in TCFCAL_PG_BIN"
    );
}

/// PostgreSQL refuses to run as root: as root, the server runs as the `postgres` user that
/// Debian's package creates.
fn running_as_root() -> bool {
    Command::new("id")
        .arg("-u")
        .output()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim() == "0")
        .unwrap_or(false)
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

impl Server {
    /// The server this test process shares.
    pub fn shared() -> &'static Server {
        static SERVER: OnceLock<Server> = OnceLock::new();
        SERVER.get_or_init(|| Server::start("shared"))
    }

    /// A server of the caller's own (a test that kills it).
    pub fn start(name: &str) -> Server {
        static COUNT: AtomicU32 = AtomicU32::new(0);
        let bin = bin_dir();
        let as_postgres = running_as_root();
        let folder = std::env::temp_dir().join(format!(
            "tcfcal-pg-{}-{name}-{}",
            std::process::id(),
            COUNT.fetch_add(1, Ordering::Relaxed)
        ));
        let _ = std::fs::remove_dir_all(&folder);
        std::fs::create_dir_all(&folder).unwrap();
        let password_file = folder.join("pw");
        std::fs::write(&password_file, ADMIN_PASSWORD).unwrap();
        if as_postgres {
            let ok = Command::new("chown")
                .args(["-R", "postgres:postgres"])
                .arg(&folder)
                .status()
                .unwrap()
                .success();
            assert!(ok, "chown of {} to postgres", folder.display());
        }
        let server = Server {
            port: free_port(),
            folder,
            bin,
            as_postgres,
        };
        let data = server.data();
        server.run_tool(
            "initdb",
            &[
                "-D",
                data.to_str().unwrap(),
                "-U",
                ADMIN,
                "-A",
                "scram-sha-256",
                "--pwfile",
                password_file.to_str().unwrap(),
                "-E",
                "UTF8",
                "--locale",
                "C",
            ],
        );
        // Test settings: loopback only, a socket folder of its own, no fsync (the tests kill
        // the server, never the machine); commits are written before they are confirmed
        // (synchronous_commit stays on), so a killed server keeps every run it confirmed.
        let config = format!(
            "\nlisten_addresses = '127.0.0.1'\nport = {}\nunix_socket_directories = '{}'\nfsync = off\nfull_page_writes = off\nmax_connections = 60\nshared_buffers = 32MB\n",
            server.port,
            server.folder.display()
        );
        let conf = data.join("postgresql.conf");
        let mut text = std::fs::read_to_string(&conf).unwrap();
        text += &config;
        std::fs::write(&conf, text).unwrap();
        server.pg_ctl_start();
        server.watch();
        server
    }

    fn data(&self) -> PathBuf {
        self.folder.join("data")
    }

    fn command(&self, tool: &str) -> Command {
        let path = self.bin.join(tool);
        if self.as_postgres {
            let mut c = Command::new("runuser");
            c.args(["-u", "postgres", "--"]).arg(path);
            c
        } else {
            Command::new(path)
        }
    }

    fn run_tool(&self, tool: &str, args: &[&str]) {
        let out = self
            .command(tool)
            .args(args)
            .stdin(Stdio::null())
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{tool} {args:?}: {}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
    }

    fn pg_ctl_start(&self) {
        let data = self.data();
        let log = self.folder.join("log");
        self.run_tool(
            "pg_ctl",
            &[
                "-D",
                data.to_str().unwrap(),
                "-l",
                log.to_str().unwrap(),
                "-w",
                "-t",
                "60",
                "start",
            ],
        );
    }

    /// Stops the server at once (as a crash or a killed machine would).
    pub fn kill(&self) {
        let data = self.data();
        self.run_tool(
            "pg_ctl",
            &["-D", data.to_str().unwrap(), "-m", "immediate", "stop"],
        );
    }

    /// Starts it again after [`Server::kill`].
    pub fn restart(&self) {
        self.pg_ctl_start();
    }

    /// A process that waits for this test process to end, then stops the server and removes
    /// its folder.
    fn watch(&self) {
        let pg_ctl = self.bin.join("pg_ctl");
        let stop = if self.as_postgres {
            format!(
                "runuser -u postgres -- {} -D {} -m immediate stop",
                pg_ctl.display(),
                self.data().display()
            )
        } else {
            format!(
                "{} -D {} -m immediate stop",
                pg_ctl.display(),
                self.data().display()
            )
        };
        let script = format!(
            "while kill -0 {pid} 2>/dev/null; do sleep 0.5; done; {stop}; rm -rf {folder}",
            pid = std::process::id(),
            folder = self.folder.display()
        );
        use std::os::unix::process::CommandExt;
        // Never waited for: the watcher outlives this process on purpose.
        #[allow(clippy::zombie_processes)]
        Command::new("sh")
            .args(["-c", &script])
            // A process group of its own: a runner that kills the test's group (a timeout)
            // does not take the watcher with it, and the server is still stopped.
            .process_group(0)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
    }

    /// Runs SQL as the superuser (in `database`) with psql; panics with psql's words if it fails.
    pub fn admin_sql(&self, database: &str, sql: &str) -> String {
        let out = self.psql(ADMIN, ADMIN_PASSWORD, database, sql);
        assert!(
            out.status.success(),
            "psql as {ADMIN}: {sql}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8_lossy(&out.stdout).trim().to_owned()
    }

    /// psql as `user`: its output, to look at refusals.
    pub fn psql(
        &self,
        user: &str,
        password: &str,
        database: &str,
        sql: &str,
    ) -> std::process::Output {
        Command::new(self.bin.join("psql"))
            .args(["-X", "-q", "-t", "-A", "-v", "ON_ERROR_STOP=1"])
            .args([
                "-h",
                "127.0.0.1",
                "-p",
                &self.port.to_string(),
                "-U",
                user,
                "-d",
                database,
            ])
            .args(["-c", sql])
            .env("PGPASSWORD", password)
            .env("PGCONNECT_TIMEOUT", "5")
            .stdin(Stdio::null())
            .output()
            .unwrap()
    }

    /// A new database of the caller's (its name, made unique here), owned by the superuser.
    pub fn database(&self, name: &str) -> String {
        static COUNT: AtomicU32 = AtomicU32::new(0);
        let db = format!("{name}_{}", COUNT.fetch_add(1, Ordering::Relaxed));
        self.admin_sql("postgres", &format!("CREATE DATABASE {db}"));
        db
    }

    /// A login role of the caller's with `password`, in `group` (e.g. tcfcal_technician,
    /// which `tcfcal history init` must have made).
    pub fn user(&self, name: &str, password: &str, group: Option<&str>) -> String {
        static COUNT: AtomicU32 = AtomicU32::new(0);
        let user = format!(
            "{name}_{}_{}",
            std::process::id(),
            COUNT.fetch_add(1, Ordering::Relaxed)
        );
        let group = group.map(|g| format!(" IN ROLE {g}")).unwrap_or_default();
        self.admin_sql(
            "postgres",
            &format!("CREATE ROLE {user} LOGIN PASSWORD '{password}'{group}"),
        );
        user
    }

    /// The URI tcfcal is given for `user` on `database` (no password: PGPASSWORD gives it).
    pub fn uri(&self, user: &str, database: &str) -> String {
        format!(
            "postgresql://{user}@127.0.0.1:{}/{database}?sslmode=disable&connect_timeout=2",
            self.port
        )
    }
}
