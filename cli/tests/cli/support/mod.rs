//! What the CLI tests share: the `gauntlet` binary, temporary directories,
//! polling with a deadline, Parquet rows, and (from the service's test
//! support, the one copy) the textbook formulas the statistics are checked
//! against.

#![allow(dead_code)] // not every topic module uses every helper

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

use tempfile::TempDir;

#[path = "../../../../service/tests/service/support/textbook.rs"]
pub mod textbook;

pub mod s3;
pub mod server;
pub mod slurm_cluster;

/// The CI's Python (`GAUNTLET_PYTHON`, else `python3`) if it can import
/// `module`; otherwise the test fails with `how` (how to get one).
pub fn python_importing(module: &str, how: &str) -> String {
    let python = std::env::var("GAUNTLET_PYTHON").unwrap_or_else(|_| "python3".into());
    let probe = Command::new(&python)
        .args(["-c", &format!("import {module}")])
        .output();
    match probe {
        Ok(o) if o.status.success() => python,
        _ => panic!("{python} cannot import {module}: {how}"),
    }
}

/// [`python_importing`] polars, as scripts/test's venv has it.
pub fn python_with_polars() -> String {
    python_importing(
        "polars",
        "run the tests with scripts/test (it makes a venv with pyarrow and polars), or set \
         GAUNTLET_PYTHON to a Python that has them",
    )
}

/// `campaign summary DIR --json` without what names the directory
/// (`campaign`) or times the flights (`wall_time_ms`, wherever it is): what
/// two directories holding the same runs must agree on.
pub fn summary_of_runs(dir: &Path) -> serde_json::Value {
    summary_without_place(&gauntlet_ok(&[
        "campaign",
        "summary",
        dir.to_str().unwrap(),
        "--json",
    ]))
}

/// The output of `campaign summary --json` less what names the campaign or
/// times the flights (as [`summary_of_runs`]).
pub fn summary_without_place(out: &Output) -> serde_json::Value {
    fn strip_wall_time(v: &mut serde_json::Value) {
        match v {
            serde_json::Value::Object(o) => {
                o.remove("wall_time_ms");
                o.values_mut().for_each(strip_wall_time);
            }
            serde_json::Value::Array(a) => a.iter_mut().for_each(strip_wall_time),
            _ => {}
        }
    }
    let mut v = stdout_json(out);
    if let Some(o) = v.as_object_mut() {
        o.remove("campaign");
    }
    strip_wall_time(&mut v);
    v
}

/// `campaign run campaigns/smoke.toml --out out --threads 2`: the local run
/// the sharded, Slurm and object-storage tests compare against.
pub fn run_smoke(out: &Path) {
    run_spec(&repo().join("campaigns/smoke.toml"), out);
}

/// `campaign run SPEC --campaigns campaigns --out out --threads 2`.
pub fn run_spec(spec: &Path, out: &Path) {
    gauntlet_ok(&[
        "campaign",
        "run",
        &spec.to_string_lossy(),
        "--campaigns",
        &repo().join("campaigns").to_string_lossy(),
        "--out",
        out.to_str().unwrap(),
        "--threads",
        "2",
    ]);
}

/// Runs the `gauntlet` binary of this build with `args`.
pub fn gauntlet(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_gauntlet"))
        .args(args)
        .output()
        .expect("the gauntlet binary runs")
}

/// [`gauntlet`], asserting it succeeded (its stderr as the message).
pub fn gauntlet_ok(args: &[&str]) -> Output {
    let out = gauntlet(args);
    assert!(
        out.status.success(),
        "gauntlet {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// stdout as JSON.
pub fn stdout_json(out: &Output) -> serde_json::Value {
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "stdout is not JSON ({e}): {}",
            String::from_utf8_lossy(&out.stdout)
        )
    })
}

/// The workspace root.
pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// A file of `campaigns/paper/`.
pub fn paper_file(name: &str) -> String {
    format!("{}/../campaigns/paper/{name}", env!("CARGO_MANIFEST_DIR"))
}

/// A fresh temporary directory, removed when the returned guard drops (keep
/// it alive for as long as anything, a child process too, uses it).
pub fn temp_dir(name: &str) -> TempDir {
    tempfile::Builder::new()
        .prefix(&format!("gauntlet-{name}-"))
        .tempdir()
        .expect("a temporary directory")
}

/// Polls `probe` (every 20 ms) until it returns `Ok`, or panics after
/// `timeout` naming `what` and the last `Err` it returned (the state seen).
pub fn wait_for<T, E: std::fmt::Display>(
    timeout: Duration,
    what: &str,
    mut probe: impl FnMut() -> Result<T, E>,
) -> T {
    let deadline = Instant::now() + timeout;
    loop {
        match probe() {
            Ok(v) => return v,
            Err(last) => assert!(
                Instant::now() < deadline,
                "timed out after {timeout:?} waiting for {what}; last seen: {last}"
            ),
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// [`wait_for`] a condition.
pub fn wait_until(timeout: Duration, what: &str, mut cond: impl FnMut() -> bool) {
    wait_for(timeout, what, || if cond() { Ok(()) } else { Err("false") })
}

/// Complete parts (`*.parquet`, not the temporary files a writer renames)
/// in a campaign directory's `runs/`.
pub fn complete_parts(dir: &Path) -> usize {
    std::fs::read_dir(dir.join("runs")).map_or(0, |d| {
        d.filter(|e| {
            e.as_ref()
                .is_ok_and(|e| e.path().extension().is_some_and(|x| x == "parquet"))
        })
        .count()
    })
}

/// Starts `gauntlet ARGS` (a campaign writing into `dir`) and returns it
/// once `dir` holds `parts` complete parts, for a test to kill it there.
/// Panics if it exits first: a run that ended without them never writes them.
pub fn spawn_until_parts(args: &[&str], dir: &Path, parts: usize) -> std::process::Child {
    let mut child = Command::new(env!("CARGO_BIN_EXE_gauntlet"))
        .args(args)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    wait_until(
        Duration::from_secs(120),
        &format!("{parts} complete part(s) in {}", dir.display()),
        || {
            if complete_parts(dir) >= parts {
                return true;
            }
            if let Some(status) = child.try_wait().unwrap() {
                panic!("gauntlet {args:?} exited ({status}) before writing {parts} part(s)");
            }
            false
        },
    );
    child
}

/// Every row of a campaign directory's parts as JSON (f64 as bits), sorted
/// by run index, without the wall time (which is not reproducible).
pub fn rows(dir: &Path) -> Vec<serde_json::Value> {
    let mut out = Vec::new();
    let mut parts: Vec<_> = std::fs::read_dir(dir.join("runs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    parts.sort();
    for p in parts {
        let file = std::fs::File::open(&p).unwrap();
        let reader = parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder::try_new(file)
            .unwrap()
            .build()
            .unwrap();
        for batch in reader {
            let batch = batch.unwrap();
            let schema = batch.schema();
            for row in 0..batch.num_rows() {
                let mut obj = serde_json::Map::new();
                for (c, field) in schema.fields().iter().enumerate() {
                    obj.insert(field.name().clone(), cell(batch.column(c).as_ref(), row));
                }
                obj.remove("wall_time_ms");
                out.push(serde_json::Value::Object(obj));
            }
        }
    }
    out.sort_by_key(|v| v["run_index"].as_u64().unwrap());
    out
}

/// One cell as JSON; f64 as its bits, so NaN compares equal and nothing is rounded.
pub fn cell(col: &dyn arrow_array::Array, row: usize) -> serde_json::Value {
    use arrow_array::cast::AsArray;
    use arrow_array::types::{Float64Type, UInt32Type, UInt64Type};
    use arrow_schema::DataType;
    if col.is_null(row) {
        return serde_json::Value::Null;
    }
    match col.data_type() {
        DataType::Utf8 => serde_json::json!(col.as_string::<i32>().value(row)),
        DataType::UInt64 => serde_json::json!(col.as_primitive::<UInt64Type>().value(row)),
        DataType::UInt32 => serde_json::json!(col.as_primitive::<UInt32Type>().value(row)),
        DataType::Float64 => {
            serde_json::json!(col.as_primitive::<Float64Type>().value(row).to_bits())
        }
        DataType::Boolean => serde_json::json!(col.as_boolean().value(row)),
        DataType::List(_) => {
            let list = col.as_list::<i32>().value(row);
            serde_json::Value::Array((0..list.len()).map(|i| cell(list.as_ref(), i)).collect())
        }
        DataType::Struct(fields) => {
            let s = col.as_struct();
            serde_json::Value::Object(
                fields
                    .iter()
                    .zip(s.columns())
                    .map(|(f, c)| (f.name().clone(), cell(c.as_ref(), row)))
                    .collect(),
            )
        }
        other => panic!("unexpected column type {other}"),
    }
}

/// A Parquet file's record batches.
pub fn batches(parquet: Vec<u8>) -> Vec<arrow_array::RecordBatch> {
    parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder::try_new(bytes::Bytes::from(
        parquet,
    ))
    .unwrap()
    .build()
    .unwrap()
    .map(|b| b.unwrap())
    .collect()
}

/// A Float64 column over batches, nulls as `None`.
pub fn f64s(batches: &[arrow_array::RecordBatch], col: &str) -> Vec<Option<f64>> {
    use arrow_array::cast::AsArray;
    use arrow_array::types::Float64Type;
    use arrow_array::Array;
    batches
        .iter()
        .flat_map(|b| {
            let a = b.column_by_name(col).unwrap().as_primitive::<Float64Type>();
            (0..a.len())
                .map(|i| a.is_valid(i).then(|| a.value(i)))
                .collect::<Vec<_>>()
        })
        .collect()
}

/// A UInt64 column over batches.
pub fn u64s(batches: &[arrow_array::RecordBatch], col: &str) -> Vec<u64> {
    use arrow_array::cast::AsArray;
    use arrow_array::types::UInt64Type;
    batches
        .iter()
        .flat_map(|b| {
            b.column_by_name(col)
                .unwrap()
                .as_primitive::<UInt64Type>()
                .values()
                .to_vec()
        })
        .collect()
}

/// The true count of a Boolean column over batches.
pub fn trues(batches: &[arrow_array::RecordBatch], col: &str) -> usize {
    use arrow_array::cast::AsArray;
    batches
        .iter()
        .map(|b| b.column_by_name(col).unwrap().as_boolean().true_count())
        .sum()
}
