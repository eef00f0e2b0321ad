//! The history database's schema and its migrations: `PRAGMA user_version` says which
//! migrations a file has had; a new schema version is one more entry in [`MIGRATIONS`].
//! Also the checks that refuse, before anything is written, a file that is not a tcfcal
//! history or that a newer build made.

use std::io::Read;
use std::path::Path;

use rusqlite::Connection;

use super::HistoryError;

/// `PRAGMA application_id` of every tcfcal history: "tcfh" in ASCII.
pub const APPLICATION_ID: i32 = 0x7463_6668;

/// The migrations, in order: entry `i` takes a database from version `i` to `i + 1`.
pub const MIGRATIONS: &[&str] = &[
    // v1: one row per recorded run.
    "CREATE TABLE runs (
        id INTEGER PRIMARY KEY,
        kind TEXT NOT NULL,
        time_unix_s INTEGER NOT NULL,
        cell TEXT NOT NULL,
        sensor TEXT NOT NULL,
        tool TEXT NOT NULL,
        estimator TEXT,
        tcf_x_mm REAL, tcf_y_mm REAL, tcf_z_mm REAL,
        tcf_qw REAL, tcf_qx REAL, tcf_qy REAL, tcf_qz REAL,
        deviation_position_mm REAL,
        deviation_axis_deg REAL,
        tolerance_mm REAL,
        tolerance_deg REAL,
        verdict TEXT NOT NULL,
        repeat_runs INTEGER,
        repeatability_mm REAL,
        note TEXT NOT NULL,
        trace_path TEXT,
        software TEXT NOT NULL
    );
    CREATE INDEX runs_by_tool_and_time ON runs (tool, time_unix_s);
    -- `schema_written_by`: the build that last migrated the file (named when an older build
    -- refuses it).
    CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);",
    // v2: runs that failed are kept too (verdict `failed`), with why.
    "ALTER TABLE runs ADD COLUMN error TEXT;",
    // v3: the change from the TCF in use, which the verdict judges (the deviation is from the
    // reference): the drift plot's band applies to it.
    "ALTER TABLE runs ADD COLUMN change_position_mm REAL;
    ALTER TABLE runs ADD COLUMN change_axis_deg REAL;",
    // v4: every run gets an id unique across the plant (a random UUID, version 4), so a run
    // sent to the plant history, or recorded from the queue of waiting runs, is kept once.
    // randomblob() is drawn anew for each row.
    "ALTER TABLE runs ADD COLUMN run_id TEXT;
    UPDATE runs SET run_id = lower(hex(randomblob(4)) || '-' || hex(randomblob(2)) || '-4'
        || substr(hex(randomblob(2)), 2) || '-' || substr('89ab', 1 + (abs(random()) % 4), 1)
        || substr(hex(randomblob(2)), 2) || '-' || hex(randomblob(6)));
    CREATE UNIQUE INDEX runs_by_run_id ON runs (run_id);",
];

/// The schema version this build writes.
pub fn latest_version() -> i64 {
    MIGRATIONS.len() as i64
}

/// Refuses a file that is not SQLite at all (a text file, a session), reading only its
/// header: SQLite itself would only notice at the first query.
pub fn check_header(path: &Path) -> Result<(), HistoryError> {
    let shown = path.display().to_string();
    // Not `File::open`: a named pipe given as the history would block it for ever.
    let mut file = match crate::files::open_input(path) {
        Ok(file) => file,
        Err(crate::files::FileError::Read { source, .. })
            if source.kind() == std::io::ErrorKind::NotFound =>
        {
            return Ok(());
        }
        Err(crate::files::FileError::Read { source, .. }) => {
            return Err(HistoryError::Io {
                path: shown,
                source,
            });
        }
        Err(crate::files::FileError::NotAFile { kind, .. }) => {
            return Err(HistoryError::Foreign {
                path: shown,
                why: format!("it is {kind}, not a file"),
            });
        }
        Err(other) => {
            return Err(HistoryError::Io {
                path: shown,
                source: std::io::Error::other(other.to_string()),
            });
        }
    };
    let mut header = Vec::with_capacity(100);
    file.by_ref()
        .take(100)
        .read_to_end(&mut header)
        .map_err(|source| HistoryError::Io {
            path: shown.clone(),
            source,
        })?;
    // An empty file is a database SQLite has not written yet.
    if header.is_empty() {
        return Ok(());
    }
    if !header.starts_with(b"SQLite format 3\0") {
        return Err(HistoryError::Foreign {
            path: shown,
            why: "it is not an SQLite database".into(),
        });
    }
    let length = file
        .metadata()
        .map_err(|source| HistoryError::Io {
            path: shown.clone(),
            source,
        })?
        .len();
    check_length(path, &header, length)
}

/// Refuses a file shorter than the pages its header counts (a copy cut short): SQLite's own
/// checks pass a file that lacks only part of its last page. Only when no log (`-wal`,
/// `-journal`) is beside it: while one is, a writer may be growing the file and the log
/// holds what the file lacks (file format: sqlite.org/fileformat2.html, "The Database
/// Header": the page size at offset 16, the page count at 28, valid when the number at 92
/// equals the change counter at 24).
fn check_length(path: &Path, header: &[u8], length: u64) -> Result<(), HistoryError> {
    let sidecar = |suffix: &str| {
        let mut name = path.as_os_str().to_owned();
        name.push(suffix);
        std::fs::metadata(std::path::PathBuf::from(name)).is_ok_and(|m| m.len() > 0)
    };
    if header.len() < 100 || sidecar("-wal") || sidecar("-journal") {
        return Ok(());
    }
    let be16 = |at: usize| u32::from(u16::from_be_bytes([header[at], header[at + 1]]));
    let be32 = |at: usize| {
        u32::from_be_bytes([header[at], header[at + 1], header[at + 2], header[at + 3]])
    };
    let page_size = match be16(16) {
        1 => 65_536,
        n => n,
    };
    let pages = be32(28);
    let valid = be32(92) == be32(24) && pages > 0;
    if !valid || !(512..=65_536).contains(&page_size) || !page_size.is_power_of_two() {
        return Ok(());
    }
    let expected = u64::from(pages) * u64::from(page_size);
    if length < expected {
        return Err(HistoryError::Damaged {
            path: path.display().to_string(),
            why: format!(
                "the file is {length} bytes but its header counts {pages} pages of {page_size} bytes ({expected} bytes): it was cut short, an incomplete copy"
            ),
        });
    }
    Ok(())
}

/// Brings the database to the latest version, or refuses it unchanged: a newer version, or
/// an SQLite file of another program. Runs in one immediate transaction, so two instances
/// opening the same new file migrate it once.
pub fn migrate(connection: &mut Connection, shown: &str) -> Result<(), HistoryError> {
    let sql = |e: rusqlite::Error| HistoryError::Sql {
        path: shown.to_owned(),
        source: e,
    };
    // Up to date: nothing to write, so no write lock is taken (a history that another
    // process is writing to opens at once).
    let before = inspect(connection, shown)?;
    if !before.fresh && before.version == latest_version() {
        return Ok(());
    }
    let transaction = connection
        .transaction_with_behavior(rusqlite::TransactionBehavior::Immediate)
        .map_err(|e| match e.sqlite_error_code() {
            Some(rusqlite::ErrorCode::NotADatabase) => HistoryError::Foreign {
                path: shown.to_owned(),
                why: "it is not an SQLite database".into(),
            },
            _ => sql(e),
        })?;
    let Inspected { version, .. } = inspect(&transaction, shown)?;
    if version == latest_version() {
        // Nothing to write: the transaction ends without a change.
        return Ok(());
    }
    transaction
        .pragma_update(None, "application_id", APPLICATION_ID)
        .map_err(sql)?;
    for (from, migration) in MIGRATIONS.iter().enumerate().skip(version as usize) {
        transaction.execute_batch(migration).map_err(sql)?;
        transaction
            .pragma_update(None, "user_version", from as i64 + 1)
            .map_err(sql)?;
    }
    transaction
        .execute(
            "INSERT OR REPLACE INTO meta (key, value) VALUES ('schema_written_by', ?1)",
            [crate::software_version()],
        )
        .map_err(sql)?;
    transaction.commit().map_err(sql)
}

/// What a file's header fields say, once it is known to be a tcfcal history of a version
/// this build reads (or a fresh, empty database).
pub struct Inspected {
    /// An empty database nobody has written yet.
    pub fresh: bool,
    pub version: i64,
}

/// Refuses, without writing, an SQLite file of another program or of a newer build.
pub fn inspect(connection: &Connection, shown: &str) -> Result<Inspected, HistoryError> {
    let sql = |e: rusqlite::Error| HistoryError::Sql {
        path: shown.to_owned(),
        source: e,
    };
    // One statement, so one snapshot: read one by one outside a transaction, another
    // process creating the same new history could commit between the reads (no id yet, then
    // its tables), and the half-seen file would pass for another program's.
    let (application_id, version, tables): (i32, i64, i64) = connection
        .query_row(
            "SELECT (SELECT application_id FROM pragma_application_id()), \
                    (SELECT user_version FROM pragma_user_version()), \
                    (SELECT count(*) FROM sqlite_master)",
            [],
            |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?)),
        )
        .map_err(sql)?;
    let fresh = application_id == 0 && version == 0 && tables == 0;
    if !fresh && application_id != APPLICATION_ID {
        return Err(HistoryError::Foreign {
            path: shown.to_owned(),
            why: "it is an SQLite database of another program".into(),
        });
    }
    if version < 0 {
        return Err(HistoryError::Foreign {
            path: shown.to_owned(),
            why: format!("its schema version {version} is not one tcfcal writes"),
        });
    }
    if version > latest_version() {
        // Only read: the file stays as the newer build left it.
        let written_by = connection
            .query_row(
                "SELECT value FROM meta WHERE key = 'schema_written_by'",
                [],
                |r| r.get::<_, String>(0),
            )
            .unwrap_or_else(|_| "a newer tcfcal".into());
        return Err(HistoryError::Newer {
            path: shown.to_owned(),
            version,
            written_by,
        });
    }
    Ok(Inspected { fresh, version })
}

/// Refuses a damaged file (a page missing, a page overwritten) before anything reads or
/// writes it: SQLite's `quick_check`, which reads every page once.
pub fn check_integrity(connection: &Connection, shown: &str) -> Result<(), HistoryError> {
    let damaged = |why: String| HistoryError::Damaged {
        path: shown.to_owned(),
        why,
    };
    let mut statement = match connection.prepare("PRAGMA quick_check") {
        Ok(statement) => statement,
        Err(e) => return Err(damaged(e.to_string())),
    };
    let rows: Result<Vec<String>, _> = statement
        .query_map([], |r| r.get::<_, String>(0))
        .and_then(|rows| rows.collect());
    match rows {
        Ok(rows) if rows.len() == 1 && rows[0] == "ok" => Ok(()),
        Ok(rows) => Err(damaged(one_line(
            &rows.into_iter().take(2).collect::<Vec<_>>().join("; "),
        ))),
        Err(e) => Err(damaged(one_line(&e.to_string()))),
    }
}

/// SQLite's multi-line reports as one line of a message.
fn one_line(text: &str) -> String {
    text.split_whitespace().collect::<Vec<_>>().join(" ")
}
