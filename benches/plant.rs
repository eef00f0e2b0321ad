//! The plant history at plant scale: a throwaway PostgreSQL 15 filled with ~5 million
//! synthetic runs (1,000 cells × 3 tools over 10 years), then the queries tcfcal runs,
//! through tcfcal's own client, as a technician: one tool's history and drift (goal under
//! 100 ms), the plant overview (goal under 1 s), recording one run without its trace (goal
//! under 50 ms). `cargo bench --bench plant` (run it niced: `nice -n 10`); `TCFCAL_BENCH_RUNS`
//! changes the number of runs. Figures in docs/benchmarks.md, "Plant history".
#![allow(clippy::unwrap_used, clippy::expect_used)] // a benchmark: a failure is the message

#[path = "../tests/it/plant/server.rs"]
#[allow(dead_code)] // the tests use more of it than the benchmark
mod server;

use std::time::{Duration, Instant};

use tcfcal::history::plant::{PlantHistory, PlantTarget};
use tcfcal::history::{Entry, EntryKind, Filter, RunId};
use tcfcal::workflow::Identifiers;

const CELLS: i64 = 1_000;
const TOOLS: i64 = 3;
const YEARS_S: i64 = 10 * 365 * 86_400;
const START: i64 = 1_500_000_000;

fn median(mut samples: Vec<Duration>) -> Duration {
    samples.sort();
    samples[samples.len() / 2]
}

fn max(samples: &[Duration]) -> Duration {
    samples.iter().copied().max().unwrap_or_default()
}

fn main() {
    let runs: i64 = std::env::var("TCFCAL_BENCH_RUNS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(5_000_000);
    let server = server::Server::start("bench");
    let db = server.database("bench");
    let admin = format!(
        "postgresql://{}:{}@127.0.0.1:{}/{db}?sslmode=disable",
        server::ADMIN,
        server::ADMIN_PASSWORD,
        server.port
    );
    PlantHistory::init(&PlantTarget::parse(&admin).unwrap()).unwrap();
    let started = Instant::now();
    // Runs spread evenly over the pairs and over ten years; one in five a check, one in
    // fifty outside the tolerance, one in a hundred failed.
    server.admin_sql(
        &db,
        &format!(
            "INSERT INTO tcfcal.runs (run_id, kind, time_unix_s, cell, sensor, tool, estimator,
                tcf_x_mm, tcf_y_mm, tcf_z_mm, tcf_qw, tcf_qx, tcf_qy, tcf_qz,
                deviation_position_mm, deviation_axis_deg, change_position_mm, change_axis_deg,
                tolerance_mm, tolerance_deg, verdict, note, software)
             SELECT gen_random_uuid(),
                (ARRAY['calibration', 'check', 'check', 'check', 'reference'])[1 + g % 5],
                {START} + (g::bigint * {YEARS_S} / {runs}),
                'cell ' || lpad(((g / {TOOLS}) % {CELLS})::text, 4, '0'),
                'sensor ' || ((g / {TOOLS}) % {CELLS}),
                'tool ' || (g % {TOOLS}),
                'timing', 1.0, 2.0, 180.0, 1.0, 0.0, 0.0, 0.0,
                (g % 97) / 1000.0, (g % 89) / 1000.0, (g % 13) / 1000.0, (g % 7) / 1000.0,
                0.1, 0.25,
                CASE WHEN g % 100 = 7 THEN 'failed' WHEN g % 50 = 3 THEN 'outside' ELSE 'within' END,
                '', 'tcfcal bench'
             FROM generate_series(0, {runs} - 1) g"
        ),
    );
    server.admin_sql(&db, "VACUUM ANALYZE tcfcal.runs");
    let fill = started.elapsed();
    let size = server.admin_sql(
        &db,
        "SELECT pg_size_pretty(pg_total_relation_size('tcfcal.runs'))",
    );
    println!(
        "filled {runs} runs in {:.0} s ({size} with indexes)",
        fill.as_secs_f64()
    );

    let tech = server.user("bench", "pw", Some("tcfcal_technician"));
    let target = PlantTarget::parse(&format!(
        "postgresql://{tech}:pw@127.0.0.1:{}/{db}?sslmode=disable",
        server.port
    ))
    .unwrap();
    let mut plant = PlantHistory::connect(&target).unwrap();

    // One tool's history and drift: every run of one tool in one cell, oldest first.
    let mut history = Vec::new();
    let mut rows = 0;
    for i in 0..30 {
        let cell = format!("cell {:04}", (i * 37) % CELLS);
        let filter = Filter {
            cell: Some(cell),
            tool: Some(format!("tool {}", i % TOOLS)),
            ..Filter::default()
        };
        let t = Instant::now();
        let entries = plant.entries(&filter).unwrap();
        history.push(t.elapsed());
        rows = entries.len();
        assert!(
            entries
                .windows(2)
                .all(|w| w[0].time_unix_s <= w[1].time_unix_s)
        );
    }
    println!(
        "one tool's history and drift ({rows} runs): median {:.1} ms, max {:.1} ms (goal < 100 ms)",
        median(history.clone()).as_secs_f64() * 1e3,
        max(&history).as_secs_f64() * 1e3
    );

    let mut overview = Vec::new();
    let mut pairs = 0;
    for _ in 0..5 {
        let t = Instant::now();
        pairs = plant.overview().unwrap().len();
        overview.push(t.elapsed());
    }
    assert_eq!(pairs as i64, CELLS * TOOLS);
    println!(
        "plant overview ({pairs} cells × tools): median {:.0} ms, max {:.0} ms (goal < 1 s)",
        median(overview.clone()).as_secs_f64() * 1e3,
        max(&overview).as_secs_f64() * 1e3
    );

    let ids = Identifiers {
        cell: "cell 0001".into(),
        sensor: "sensor 1".into(),
        tool: "tool 1".into(),
    };
    let mut record = Vec::new();
    for n in 0..100 {
        let mut entry = Entry::failed(EntryKind::Check, "bench", &ids, START + YEARS_S + n);
        entry.run_id = Some(RunId::new().unwrap());
        let t = Instant::now();
        assert!(plant.insert(&entry, None).unwrap());
        record.push(t.elapsed());
    }
    println!(
        "recording one run without its trace: median {:.1} ms, max {:.1} ms (goal < 50 ms)",
        median(record.clone()).as_secs_f64() * 1e3,
        max(&record).as_secs_f64() * 1e3
    );
    server.kill();
}
