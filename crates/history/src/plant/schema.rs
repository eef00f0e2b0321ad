//! The plant history's schema in PostgreSQL and its migrations, in the database's own
//! `tcfcal` schema: `tcfcal.meta` says which migrations it has had, and a new version is one
//! more entry in [`MIGRATIONS`]. Also the two group roles and what they may do: technicians
//! add runs and read (never UPDATE, DELETE or TRUNCATE: the server refuses, whatever client
//! they use), viewers only read.

/// The migrations, in order: entry `i` takes the schema from version `i` to `i + 1`. Static
/// SQL only: nothing is ever built from a value.
pub const MIGRATIONS: &[&str] = &[
    // v1: one row per run, its trace gzip-compressed beside it.
    "CREATE TABLE tcfcal.runs (
        id bigint GENERATED ALWAYS AS IDENTITY PRIMARY KEY,
        run_id uuid NOT NULL UNIQUE,
        kind text NOT NULL
            CHECK (kind IN ('commissioning', 'reference', 'calibration', 'check', 'repeat')),
        time_unix_s bigint NOT NULL,
        cell text NOT NULL,
        sensor text NOT NULL,
        tool text NOT NULL,
        estimator text,
        tcf_x_mm double precision, tcf_y_mm double precision, tcf_z_mm double precision,
        tcf_qw double precision, tcf_qx double precision, tcf_qy double precision,
        tcf_qz double precision,
        deviation_position_mm double precision,
        deviation_axis_deg double precision,
        change_position_mm double precision,
        change_axis_deg double precision,
        tolerance_mm double precision,
        tolerance_deg double precision,
        verdict text NOT NULL CHECK (verdict IN ('within', 'outside', 'failed')),
        repeat_runs bigint CHECK (repeat_runs >= 0),
        repeatability_mm double precision,
        note text NOT NULL,
        error text,
        software text NOT NULL,
        -- The trace's file name on the laptop that recorded the run (for people; the trace
        -- itself is in tcfcal.traces).
        trace_name text,
        -- Set by the server, never by the client (technicians may not write these columns):
        -- who sent the run, and when it arrived.
        recorded_by text NOT NULL DEFAULT current_user,
        received_at timestamptz NOT NULL DEFAULT now()
    );
    -- One tool's history and drift, in one cell or across cells.
    CREATE INDEX runs_by_tool ON tcfcal.runs (tool, time_unix_s, id);
    -- The plant overview (a skip scan over cell and tool, then the newest runs of each) and
    -- one cell's runs.
    CREATE INDEX runs_by_cell_tool ON tcfcal.runs (cell, tool, time_unix_s, id);
    CREATE INDEX runs_by_sensor ON tcfcal.runs (sensor, time_unix_s);
    CREATE TABLE tcfcal.traces (
        run_id uuid PRIMARY KEY REFERENCES tcfcal.runs (run_id),
        gzip_json bytea NOT NULL
    );",
];

/// The schema version this build writes.
pub fn latest_version() -> i64 {
    MIGRATIONS.len() as i64
}

/// What `tcfcal history init` runs before the migrations, in the same transaction: the
/// schema, its version table, and the group roles if they are missing (roles belong to the
/// whole server, so a second plant database on the same server shares them).
pub const PREPARE: &str = "
    CREATE SCHEMA IF NOT EXISTS tcfcal;
    CREATE TABLE IF NOT EXISTS tcfcal.meta (key text PRIMARY KEY, value text NOT NULL);
    DO $$
    BEGIN
        IF NOT EXISTS (SELECT FROM pg_roles WHERE rolname = 'tcfcal_technician') THEN
            CREATE ROLE tcfcal_technician NOLOGIN;
        END IF;
    -- Another database's init creating it at the same instant (roles are server-wide).
    EXCEPTION WHEN duplicate_object OR unique_violation THEN NULL;
    END
    $$;
    DO $$
    BEGIN
        IF NOT EXISTS (SELECT FROM pg_roles WHERE rolname = 'tcfcal_viewer') THEN
            CREATE ROLE tcfcal_viewer NOLOGIN;
        END IF;
    EXCEPTION WHEN duplicate_object OR unique_violation THEN NULL;
    END
    $$;";

/// What each role may do, granted anew after every migration (idempotent). Nobody but the
/// owner may change a row; technicians may insert runs and traces, but not the columns the
/// server fills in (who sent the run, when it arrived).
pub const GRANTS: &str = "
    REVOKE ALL ON SCHEMA tcfcal FROM PUBLIC;
    REVOKE ALL ON ALL TABLES IN SCHEMA tcfcal FROM PUBLIC, tcfcal_technician, tcfcal_viewer;
    GRANT USAGE ON SCHEMA tcfcal TO tcfcal_technician, tcfcal_viewer;
    GRANT SELECT ON ALL TABLES IN SCHEMA tcfcal TO tcfcal_technician, tcfcal_viewer;
    GRANT INSERT (run_id, kind, time_unix_s, cell, sensor, tool, estimator,
        tcf_x_mm, tcf_y_mm, tcf_z_mm, tcf_qw, tcf_qx, tcf_qy, tcf_qz,
        deviation_position_mm, deviation_axis_deg, change_position_mm, change_axis_deg,
        tolerance_mm, tolerance_deg, verdict, repeat_runs, repeatability_mm, note, error,
        software, trace_name) ON tcfcal.runs TO tcfcal_technician;
    GRANT INSERT ON tcfcal.traces TO tcfcal_technician;";

/// An arbitrary, fixed key for the advisory lock that makes two `init`s at once migrate once.
pub const INIT_LOCK: i64 = 0x7463_6668_0001;
