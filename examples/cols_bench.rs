use htkit::shard::reader::{stream_batches, EVAL_INPUT_COLUMNS_BUT_EDGES};
use std::time::Instant;
fn main() {
    let dir = std::env::args().nth(1).unwrap();
    let mut files: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path()).filter(|p| p.extension().is_some_and(|x| x == "parquet")).collect();
    files.sort();
    let sets: Vec<(&str, Vec<&str>)> = vec![
        ("all but edges", EVAL_INPUT_COLUMNS_BUT_EDGES.to_vec()),
        ("no history/valid/timestamps", EVAL_INPUT_COLUMNS_BUT_EDGES.iter().copied().filter(|c| !matches!(*c, "agent_history" | "agent_history_valid" | "timestamps")).collect()),
        ("no vectors", EVAL_INPUT_COLUMNS_BUT_EDGES.iter().copied().filter(|c| !matches!(*c, "vector_position" | "vector_features")).collect()),
        ("scalars only", vec!["scene_id"]),
    ];
    for round in 0..3 {
        for (name, cols) in &sets {
            let t = Instant::now();
            let mut n = 0;
            for f in &files { for b in stream_batches(f, 16, Some(cols)).unwrap() { n += b.unwrap().num_rows(); } }
            println!("{round} {name}: {:.3}s {n}", t.elapsed().as_secs_f64());
        }
    }
}
