//! The plant history: every cell's runs in one PostgreSQL database, sent there from each
//! laptop's own history (`docs/plant-history.md`). [`PlantHistory::init`] creates or migrates
//! its schema and roles (the database's owner runs it once); [`PlantHistory::connect`] opens
//! it for a technician or a viewer and refuses, untouched, a database that is not a tcfcal
//! history or has a newer schema. Every statement is static SQL with parameters.

pub mod link;
pub mod schema;
pub mod target;

use std::io::{Read, Write};

use link::{Link, LinkError};
pub use target::{PlantTarget, RootCertificate, SslMode};

use super::{Entry, EntryKind, Filter, HistoryError, OverviewRow, Row, RunId};

/// An open plant history.
pub struct PlantHistory {
    link: Link,
    shown: String,
}

impl std::fmt::Debug for PlantHistory {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.shown)
    }
}

/// What `init` found and did.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Initialised {
    pub from_version: i64,
    pub to_version: i64,
}

fn error(target: &PlantTarget, e: LinkError) -> HistoryError {
    let shown = target.shown();
    match e {
        LinkError::Unreachable(why) => HistoryError::PlantUnreachable { target: shown, why },
        LinkError::Authentication(why) | LinkError::NoDatabase(why) | LinkError::Tls(why) => {
            HistoryError::PlantRefused { target: shown, why }
        }
        LinkError::Server { code, message } if code == "42501" => HistoryError::PlantRefused {
            target: shown,
            why: format!(
                "{message}: user {} may not do this; technicians need the role tcfcal_technician (GRANT tcfcal_technician TO {}), viewers only read",
                target.user, target.user
            ),
        },
        LinkError::Server { code, message } => HistoryError::Plant {
            target: shown,
            why: format!("{message} (SQLSTATE {code})"),
        },
    }
}

/// The schema version in `tcfcal.meta`, and the build that wrote it; `None` when the database
/// has no tcfcal schema.
async fn read_version(
    client: &mut tokio_postgres::Client,
) -> Result<Option<(Option<String>, Option<String>, Option<String>)>, tokio_postgres::Error> {
    let exists = client
        .query_one(
            "SELECT to_regclass('tcfcal.meta') IS NOT NULL AND to_regclass('tcfcal.runs') IS NOT NULL",
            &[],
        )
        .await?
        .get::<_, bool>(0);
    if !exists {
        // Either no tcfcal schema, or the meta table alone (an init broken off: it runs in
        // one transaction, so this is another program's table).
        let meta = client
            .query_one("SELECT to_regclass('tcfcal.meta') IS NOT NULL", &[])
            .await?
            .get::<_, bool>(0);
        if !meta {
            return Ok(None);
        }
    }
    let rows = client
        .query(
            "SELECT key, value FROM tcfcal.meta WHERE key IN ('schema_version', 'schema_written_by', 'application')",
            &[],
        )
        .await?;
    let get = |key: &str| {
        rows.iter()
            .find(|r| r.get::<_, &str>(0) == key)
            .map(|r| r.get::<_, String>(1))
    };
    Ok(Some((
        get("application"),
        get("schema_version"),
        get("schema_written_by"),
    )))
}

const APPLICATION: &str = "tcfcal plant history";

impl PlantHistory {
    /// Connects (bounded) and checks that this is a tcfcal plant history of this build's
    /// schema; refuses, without writing, anything else.
    pub fn connect(target: &PlantTarget) -> Result<PlantHistory, HistoryError> {
        let mut link = Link::connect(target).map_err(|e| error(target, e))?;
        let found = link
            .call(async |c| read_version(c).await)
            .map_err(|e| error(target, e))?;
        let shown = target.shown();
        let foreign = |why: &str| HistoryError::PlantForeign {
            target: shown.clone(),
            why: why.into(),
        };
        let Some((application, version, written_by)) = found else {
            return Err(foreign("the database has no tcfcal schema"));
        };
        if application.as_deref() != Some(APPLICATION) {
            return Err(foreign("its schema tcfcal belongs to another program"));
        }
        let version: i64 = version
            .and_then(|v| v.parse().ok())
            .ok_or_else(|| foreign("its schema version is missing"))?;
        if version > schema::latest_version() {
            return Err(HistoryError::PlantNewer {
                target: shown,
                version,
                written_by: written_by.unwrap_or_else(|| "a newer tcfcal".into()),
            });
        }
        if version < schema::latest_version() {
            return Err(HistoryError::PlantOlder {
                target: shown,
                version,
            });
        }
        Ok(PlantHistory { link, shown })
    }

    /// Creates the schema and the roles, or migrates them to this build's version, in one
    /// transaction under an advisory lock (two at once migrate once); idempotent. A
    /// database of a newer schema or of another program is refused untouched.
    pub fn init(target: &PlantTarget) -> Result<Initialised, HistoryError> {
        let mut link = Link::connect(target).map_err(|e| error(target, e))?;
        let shown = target.shown();
        link.call(async |c| {
                let tx = c.transaction().await?;
                tx.execute("SELECT pg_advisory_xact_lock($1)", &[&schema::INIT_LOCK])
                    .await?;
                let before = {
                    let exists = tx
                        .query_one("SELECT to_regclass('tcfcal.meta') IS NOT NULL", &[])
                        .await?
                        .get::<_, bool>(0);
                    let schema_exists = tx
                        .query_one(
                            "SELECT EXISTS (SELECT FROM pg_namespace WHERE nspname = 'tcfcal')",
                            &[],
                        )
                        .await?
                        .get::<_, bool>(0);
                    if exists {
                        let rows = tx
                            .query(
                                "SELECT key, value FROM tcfcal.meta WHERE key IN ('application', 'schema_version', 'schema_written_by')",
                                &[],
                            )
                            .await?;
                        let get = |key: &str| {
                            rows.iter()
                                .find(|r| r.get::<_, &str>(0) == key)
                                .map(|r| r.get::<_, String>(1))
                        };
                        Some((get("application"), get("schema_version"), get("schema_written_by")))
                    } else if schema_exists {
                        Some((None, None, None))
                    } else {
                        None
                    }
                };
                let from = match &before {
                    None => 0,
                    Some((Some(app), Some(version), written_by)) if app == APPLICATION => {
                        match version.parse::<i64>() {
                            Ok(v) if v > schema::latest_version() => {
                                return Ok(Err(HistoryError::PlantNewer {
                                    target: shown.clone(),
                                    version: v,
                                    written_by: written_by
                                        .clone()
                                        .unwrap_or_else(|| "a newer tcfcal".into()),
                                }));
                            }
                            Ok(v) if v >= 0 => v,
                            _ => {
                                return Ok(Err(HistoryError::PlantForeign {
                                    target: shown.clone(),
                                    why: format!("its schema version `{version}` is not one tcfcal writes"),
                                }));
                            }
                        }
                    }
                    Some(_) => {
                        return Ok(Err(HistoryError::PlantForeign {
                            target: shown.clone(),
                            why: "it has a schema tcfcal that tcfcal did not make".into(),
                        }));
                    }
                };
                tx.batch_execute(schema::PREPARE).await?;
                for migration in schema::MIGRATIONS.iter().skip(from as usize) {
                    tx.batch_execute(migration).await?;
                }
                let version = schema::latest_version().to_string();
                let written_by = crate::software_version();
                for (key, value) in [
                    ("application", APPLICATION),
                    ("schema_version", version.as_str()),
                    ("schema_written_by", written_by.as_str()),
                ] {
                    tx.execute(
                        "INSERT INTO tcfcal.meta (key, value) VALUES ($1, $2)
                         ON CONFLICT (key) DO UPDATE SET value = EXCLUDED.value",
                        &[&key, &value],
                    )
                    .await?;
                }
                tx.batch_execute(schema::GRANTS).await?;
                tx.commit().await?;
                Ok(Ok(Initialised {
                    from_version: from,
                    to_version: schema::latest_version(),
                }))
            })
            .map_err(|e| match e {
                LinkError::Server { code, message } if code == "42501" => HistoryError::PlantRefused {
                    target: target.shown(),
                    why: format!(
                        "{message}: init is run by the database's owner, with the right to create roles (CREATEROLE), or create the roles tcfcal_technician and tcfcal_viewer first (docs/plant-history.md)"
                    ),
                },
                e => error(target, e),
            })?
    }

    pub fn shown(&self) -> &str {
        &self.shown
    }

    fn fail(&self, e: LinkError) -> HistoryError {
        error(self.link.target(), e)
    }

    /// Sends a run and its trace (the JSON text, compressed here) in one statement: a run
    /// whose id the plant already has is left as it is. Returns whether it was new.
    pub fn insert(
        &mut self,
        entry: &Entry,
        trace_json: Option<&[u8]>,
    ) -> Result<bool, HistoryError> {
        let run_id = entry.run_id.as_ref().ok_or_else(|| HistoryError::Plant {
            target: self.shown.clone(),
            why: "a run without a run id cannot be sent".into(),
        })?;
        let gzip = match trace_json {
            Some(bytes) => Some(gzip(bytes).map_err(|e| HistoryError::Plant {
                target: self.shown.clone(),
                why: format!("the trace could not be compressed: {e}"),
            })?),
            None => None,
        };
        let trace_name = entry
            .trace
            .as_ref()
            .and_then(|p| p.file_name())
            .map(|n| n.to_string_lossy().into_owned());
        let row = Row::of(entry, trace_name);
        let repeat_runs = row.repeat_runs.map(i64::from);
        let id = run_id.as_str();
        let sending = gzip.as_ref().map_or(0, Vec::len);
        let inserted = self
            .link
            .call_sending(sending, async |c| {
                let row = c
                    .query_one(
                        "WITH new_run AS (
                            INSERT INTO tcfcal.runs (run_id, kind, time_unix_s, cell, sensor, tool,
                                estimator, tcf_x_mm, tcf_y_mm, tcf_z_mm, tcf_qw, tcf_qx, tcf_qy,
                                tcf_qz, deviation_position_mm, deviation_axis_deg,
                                change_position_mm, change_axis_deg, tolerance_mm, tolerance_deg,
                                verdict, repeat_runs, repeatability_mm, note, error, software,
                                trace_name)
                            VALUES ($1::text::uuid, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11, $12,
                                $13, $14, $15, $16, $17, $18, $19, $20, $21, $22, $23, $24, $25,
                                $26, $27)
                            ON CONFLICT (run_id) DO NOTHING
                            RETURNING run_id
                         ), new_trace AS (
                            INSERT INTO tcfcal.traces (run_id, gzip_json)
                            SELECT run_id, $28::bytea FROM new_run WHERE $28::bytea IS NOT NULL
                            RETURNING run_id
                         )
                         SELECT (SELECT count(*) FROM new_run), (SELECT count(*) FROM new_trace)",
                        &[
                            &id,
                            &row.kind,
                            &row.time_unix_s,
                            &row.cell,
                            &row.sensor,
                            &row.tool,
                            &row.estimator,
                            &row.pose[0],
                            &row.pose[1],
                            &row.pose[2],
                            &row.pose[3],
                            &row.pose[4],
                            &row.pose[5],
                            &row.pose[6],
                            &row.deviation[0],
                            &row.deviation[1],
                            &row.change[0],
                            &row.change[1],
                            &row.tolerance[0],
                            &row.tolerance[1],
                            &row.verdict,
                            &repeat_runs,
                            &row.repeatability_mm,
                            &row.note,
                            &row.error,
                            &row.software,
                            &row.trace_path,
                            &gzip,
                        ],
                    )
                    .await?;
                Ok(row.get::<_, i64>(0) > 0)
            })
            .map_err(|e| self.fail(e))?;
        Ok(inserted)
    }

    /// The runs that match `filter`, oldest first (with `filter.newest`, only the newest
    /// that many).
    pub fn entries(&mut self, filter: &Filter) -> Result<Vec<Entry>, HistoryError> {
        let kind = filter.kind.map(EntryKind::name);
        let limit = filter.newest.map(|n| i64::try_from(n).unwrap_or(i64::MAX));
        let rows = self
            .link
            .call(async |c| {
                c.query(
                    "SELECT * FROM (
                        SELECT run_id::text, kind, time_unix_s, cell, sensor, tool, estimator,
                            tcf_x_mm, tcf_y_mm, tcf_z_mm, tcf_qw, tcf_qx, tcf_qy, tcf_qz,
                            deviation_position_mm, deviation_axis_deg, change_position_mm,
                            change_axis_deg, tolerance_mm, tolerance_deg, verdict, repeat_runs,
                            repeatability_mm, note, error, software, trace_name,
                            EXISTS (SELECT FROM tcfcal.traces t WHERE t.run_id = r.run_id), id
                        FROM tcfcal.runs r
                        WHERE ($1::text IS NULL OR tool = $1) AND ($2::text IS NULL OR cell = $2)
                            AND ($3::text IS NULL OR kind = $3)
                            AND ($4::text IS NULL OR sensor = $4)
                            AND ($5::bigint IS NULL OR time_unix_s >= $5)
                            AND ($6::bigint IS NULL OR time_unix_s < $6)
                        ORDER BY time_unix_s DESC, id DESC
                        LIMIT $7
                     ) newest ORDER BY time_unix_s, id",
                    &[
                        &filter.tool,
                        &filter.cell,
                        &kind,
                        &filter.sensor,
                        &filter.since_unix_s,
                        &filter.until_unix_s,
                        &limit,
                    ],
                )
                .await
            })
            .map_err(|e| self.fail(e))?;
        let mut entries = Vec::with_capacity(rows.len());
        for r in rows {
            let raw = (|| -> Result<(Row, bool, i64), tokio_postgres::Error> {
                Ok((
                    Row {
                        run_id: r.try_get(0)?,
                        kind: r.try_get(1)?,
                        time_unix_s: r.try_get(2)?,
                        cell: r.try_get(3)?,
                        sensor: r.try_get(4)?,
                        tool: r.try_get(5)?,
                        estimator: r.try_get(6)?,
                        pose: [
                            r.try_get(7)?,
                            r.try_get(8)?,
                            r.try_get(9)?,
                            r.try_get(10)?,
                            r.try_get(11)?,
                            r.try_get(12)?,
                            r.try_get(13)?,
                        ],
                        deviation: [r.try_get(14)?, r.try_get(15)?],
                        change: [r.try_get(16)?, r.try_get(17)?],
                        tolerance: [r.try_get(18)?, r.try_get(19)?],
                        verdict: r.try_get(20)?,
                        repeat_runs: r
                            .try_get::<_, Option<i64>>(21)?
                            .map(|n| u32::try_from(n).unwrap_or(u32::MAX)),
                        repeatability_mm: r.try_get(22)?,
                        note: r.try_get(23)?,
                        error: r.try_get(24)?,
                        software: r.try_get(25)?,
                        trace_path: None,
                        // The name on the recording laptop is only for people.
                    },
                    r.try_get(27)?,
                    r.try_get(28)?,
                ))
            })();
            let (raw, has_trace, id) = raw.map_err(|e| HistoryError::Plant {
                target: self.shown.clone(),
                why: format!("a row of an unexpected shape: {e}"),
            })?;
            let mut entry =
                raw.entry(std::path::Path::new(""))
                    .map_err(|problem| HistoryError::Plant {
                        target: self.shown.clone(),
                        why: format!("row {id}: {problem}"),
                    })?;
            entry.trace_in_plant = has_trace;
            entries.push(entry);
        }
        Ok(entries)
    }

    /// Every cell and tool with its newest calibration and newest judged run, most urgent
    /// first ([`OverviewRow::rank`]).
    pub fn overview(&mut self) -> Result<Vec<OverviewRow>, HistoryError> {
        let rows = self
            .link
            .call(async |c| {
                c.query(
                    "WITH RECURSIVE pairs (cell, tool) AS (
                        (SELECT cell, tool FROM tcfcal.runs ORDER BY cell, tool LIMIT 1)
                        UNION ALL
                        SELECT next.cell, next.tool FROM pairs p, LATERAL (
                            SELECT r.cell, r.tool FROM tcfcal.runs r
                            WHERE (r.cell, r.tool) > (p.cell, p.tool)
                            ORDER BY r.cell, r.tool LIMIT 1
                        ) next
                     )
                     SELECT p.cell, p.tool, cal.time_unix_s, judged.time_unix_s, judged.kind,
                        judged.verdict, judged.deviation_position_mm, judged.deviation_axis_deg,
                        judged.change_position_mm, judged.sensor, newest.sensor
                     FROM pairs p
                     LEFT JOIN LATERAL (
                        SELECT time_unix_s FROM tcfcal.runs r
                        WHERE r.cell = p.cell AND r.tool = p.tool
                            AND r.kind IN ('reference', 'calibration', 'repeat')
                            AND r.verdict <> 'failed'
                        ORDER BY time_unix_s DESC, id DESC LIMIT 1
                     ) cal ON true
                     LEFT JOIN LATERAL (
                        SELECT time_unix_s, kind, verdict, deviation_position_mm,
                            deviation_axis_deg, change_position_mm, sensor
                        FROM tcfcal.runs r
                        WHERE r.cell = p.cell AND r.tool = p.tool
                            AND r.kind IN ('reference', 'calibration', 'check', 'repeat')
                        ORDER BY time_unix_s DESC, id DESC LIMIT 1
                     ) judged ON true
                     LEFT JOIN LATERAL (
                        SELECT sensor FROM tcfcal.runs r
                        WHERE r.cell = p.cell AND r.tool = p.tool
                        ORDER BY time_unix_s DESC, id DESC LIMIT 1
                     ) newest ON true",
                    &[],
                )
                .await
            })
            .map_err(|e| self.fail(e))?;
        let mut out = Vec::with_capacity(rows.len());
        for r in rows {
            let row = (|| -> Result<OverviewRow, tokio_postgres::Error> {
                let kind: Option<String> = r.try_get(4)?;
                let verdict: Option<String> = r.try_get(5)?;
                let judged_sensor: Option<String> = r.try_get(9)?;
                Ok(OverviewRow {
                    cell: r.try_get(0)?,
                    tool: r.try_get(1)?,
                    sensor: judged_sensor.or(r.try_get(10)?).unwrap_or_default(),
                    last_calibration_unix_s: r.try_get(2)?,
                    last_judged: match (r.try_get::<_, Option<i64>>(3)?, kind, verdict) {
                        (Some(time), Some(kind), Some(verdict)) => Some(super::store::Judged {
                            time_unix_s: time,
                            kind: EntryKind::from_name(&kind).unwrap_or(EntryKind::Check),
                            verdict: super::Verdict::from_name(&verdict)
                                .unwrap_or(super::Verdict::Failed),
                            deviation_position_mm: r.try_get(6)?,
                            deviation_axis_deg: r.try_get(7)?,
                            change_position_mm: r.try_get(8)?,
                        }),
                        _ => None,
                    },
                })
            })();
            out.push(row.map_err(|e| HistoryError::Plant {
                target: self.shown.clone(),
                why: format!("an overview row of an unexpected shape: {e}"),
            })?);
        }
        OverviewRow::rank(&mut out);
        Ok(out)
    }

    /// The trace of a run as its JSON text, if the plant has one.
    pub fn trace(&mut self, run_id: &RunId) -> Result<Option<Vec<u8>>, HistoryError> {
        let id = run_id.as_str();
        let found = self
            .link
            .call(async |c| {
                c.query_opt(
                    "SELECT gzip_json FROM tcfcal.traces WHERE run_id = $1::text::uuid",
                    &[&id],
                )
                .await
                .map(|row| row.map(|r| r.get::<_, Vec<u8>>(0)))
            })
            .map_err(|e| self.fail(e))?;
        match found {
            None => Ok(None),
            Some(bytes) => gunzip(&bytes).map(Some).map_err(|e| HistoryError::Plant {
                target: self.shown.clone(),
                why: format!("the trace of run {run_id} is not gzip data: {e}"),
            }),
        }
    }

    /// Whether the link is still open (false once the server went away).
    pub fn is_open(&self) -> bool {
        self.link.is_open()
    }
}

fn gzip(bytes: &[u8]) -> std::io::Result<Vec<u8>> {
    let mut encoder = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    encoder.write_all(bytes)?;
    encoder.finish()
}

/// Decompresses a trace, refusing one that grows past what a trace can be (a gzip bomb from
/// a hostile database).
fn gunzip(bytes: &[u8]) -> std::io::Result<Vec<u8>> {
    const LIMIT: u64 = 1 << 30;
    let mut out = Vec::new();
    flate2::read::GzDecoder::new(bytes)
        .take(LIMIT + 1)
        .read_to_end(&mut out)?;
    if out.len() as u64 > LIMIT {
        return Err(std::io::Error::other("it unpacks to more than 1 GiB"));
    }
    Ok(out)
}
