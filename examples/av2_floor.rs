//! The floor of AV2 input, for scripts/bench_av2.sh: the least any reader of a scenario folder
//! does, timed on one thread with the files already in memory. The map JSON is tokenized and
//! nothing kept (serde's `IgnoredAny`: numbers scanned, not converted), and the scenario Parquet
//! decoded into Arrow record batches, every column. htkit's preprocess does both and then
//! checks every value, builds the lane graph, the scene and its 16 relations, labels every agent
//! and writes compressed shards.
//!
//!     cargo run --release --example av2_floor -- SCENARIO_DIR [ROUNDS]
//!
//! Prints one line of milliseconds per scenario, and the same figures as JSON on the next line.

use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use serde::de::IgnoredAny;
use std::error::Error;
use std::path::Path;
use std::time::Instant;

fn main() -> Result<(), Box<dyn Error>> {
    let mut args = std::env::args().skip(1);
    let dir = args.next().ok_or("usage: av2_floor SCENARIO_DIR [ROUNDS]")?;
    let rounds: usize = match args.next() {
        Some(r) => r.parse().map_err(|_| format!("ROUNDS `{r}` is not a count"))?,
        None => 1,
    };
    let (maps, scenarios) = read_folders(Path::new(&dir))?;
    if maps.is_empty() {
        return Err(format!("{dir}: no scenario folders with a map and a scenario").into());
    }
    let n = (maps.len() * rounds) as f64;

    let t = Instant::now();
    for _ in 0..rounds {
        for (path, bytes) in &maps {
            serde_json::from_slice::<IgnoredAny>(bytes).map_err(|e| format!("{path}: {e}"))?;
        }
    }
    let json_ms = t.elapsed().as_secs_f64() * 1e3 / n;

    let t = Instant::now();
    let mut rows = 0;
    for _ in 0..rounds {
        for (path, bytes) in &scenarios {
            let reader =
                ParquetRecordBatchReaderBuilder::try_new(bytes.clone()).and_then(|b| b.build()).map_err(|e| format!("{path}: {e}"))?;
            for batch in reader {
                rows += batch.map_err(|e| format!("{path}: {e}"))?.num_rows();
            }
        }
    }
    let parquet_ms = t.elapsed().as_secs_f64() * 1e3 / n;
    println!(
        "floor, one thread, {} scenarios x {rounds} rounds ({rows} rows): map JSON tokenized {json_ms:.3} ms + scenario Parquet decoded {parquet_ms:.3} ms = {:.3} ms per scenario",
        maps.len(),
        json_ms + parquet_ms
    );
    println!("{{\"scenarios\": {}, \"rounds\": {rounds}, \"map_json_ms\": {json_ms}, \"scenario_parquet_ms\": {parquet_ms}}}", maps.len());
    Ok(())
}

type Files = Vec<(String, bytes::Bytes)>;

/// Each folder's `log_map_archive_*.json` and `scenario_*.parquet`, read into memory.
fn read_folders(dir: &Path) -> Result<(Files, Files), Box<dyn Error>> {
    let mut folders: Vec<_> = std::fs::read_dir(dir).map_err(|e| format!("{}: {e}", dir.display()))?.collect::<Result<_, _>>()?;
    folders.sort_by_key(|e| e.file_name());
    let (mut maps, mut scenarios) = (Vec::new(), Vec::new());
    for folder in folders {
        let id = folder.file_name().to_string_lossy().into_owned();
        let map = folder.path().join(format!("log_map_archive_{id}.json"));
        let scenario = folder.path().join(format!("scenario_{id}.parquet"));
        if !(map.exists() && scenario.exists()) {
            continue;
        }
        for (path, into) in [(map, &mut maps), (scenario, &mut scenarios)] {
            let bytes = std::fs::read(&path).map_err(|e| format!("{}: {e}", path.display()))?;
            into.push((path.display().to_string(), bytes::Bytes::from(bytes)));
        }
    }
    Ok((maps, scenarios))
}
