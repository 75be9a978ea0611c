//! `htkit show`: pictures of scenes, relations, label evidence and predictions.
pub const ABOUT: &str = "\
Draws one scene as htkit sees it, in the scene frame (origin = the AGENT at t = 0, WOMD's the
SDC; x-axis = its heading): every lane vector with its driving direction (chevron at its head), intersection
vectors orange, traffic-control vectors edged red, bike lanes dotted magenta, bus lanes wide
brown; every agent's track coloured by time (history solid, future dashed) with its index, its
marker coloured by class (AGENT, AV, others) and shaped by object type (vehicle dot, bus square,
pedestrian triangle, cyclist diamond, ...; the legend lists those present); the AGENT ringed; a
scale bar. Argoverse 2 scenes also show their map's drivable areas and pedestrian crossings,
faint underneath, read from the input directory the scene manifest records; where that is gone,
the picture is drawn without them and show says so on stderr. The picture's format follows the
file name: .svg, or .png (rasterised in htkit, no browser needed).";

/// The synopsis (clap prints it after "Usage:").
pub const USAGE: &str = "\
htkit show --scenes <dir> --scene <id> [--agent i] [--out scene.svg|scene.png]
       htkit show --scenes <dir> --scene <id> --relations [--vector j] [--out f.png]
       htkit show --scenes <dir> --scene <id> --agent i --labels [<labels dir>] [--config htkit.toml]
       htkit show --scenes <dir> --scene <id> [--agent i] --model model.onnx|cv|cyra
       htkit show --scenes <dir> --report <eval out dir> --worst 20 [--by decision] [--model m] [--out gallery/]";

pub const DETAILS: &str = "\
--relations     the 16 relations of vector j (default: the vector nearest the agent at t = 0):
                pre_k / suc_k (vectors exactly k steps up / downstream) by hop, left, right,
                merge and overlap, each its own colour, with the count of each in the legend.
--labels        what the labeller measured for agent i (default 0): the raw and the cleaned
                track (frames cleaned away crossed), the lanes it drives (a blue band; the
                nearest lane's brief flickers left out) and the lane-decision positives, the
                leader; the raw and the robust speed over time against the stop and still
                thresholds, the lateral shift against the nudge and lane-change thresholds (or
                why it was not measured); the class, the lanes driven with their time spans, the
                rule that decided it and why each rule above it did not. With a labels
                directory, the stored label is shown beside it.
--model         the model's K trajectories with their probabilities, its maneuver probabilities
                against the label, its lane probabilities as a heat map (paper Figure 5). On
                WOMD scenes (the challenge's 8 s future) also the miss-threshold boxes at 3 / 5 /
                8 s around the true position, green where one of the first 6 modes falls inside,
                red for a miss, and the agent's trajectory type (docs/reference.md §7.5).
--report        a gallery: one PNG per agent with the largest minFDE in an eval report (of its
                first model, or --model), or with --by decision those whose maneuver was
                predicted wrong, and index.html to page through them (default out:
                <report>/gallery).

--scene takes the scene id (`<split>/<sequence id>`, as in `htkit label --explain`) or the bare
sequence id when it is unique; an unknown id is an error that lists the nearest ones.
Without --out the picture is <scene id>-<what>.png in the current directory (show prints its
full path).

Examples (after scripts/run_sample.sh):
    htkit show --scenes out/numbered_1_to_200 --scene numbered_1_to_200/1 --out scene.png
    htkit show --scenes out/numbered_1_to_200 --scene 1 --agent 0 --labels out/numbered_1_to_200/labels

Exit status: 0 the picture was written; 2 it could not be.";

use clap::Args as ClapArgs;
use std::path::PathBuf;

use crate::error::Result;
use crate::jobs::show::{self, ShowJob};

#[derive(ClapArgs, Debug, Clone)]
#[command(about = "Pictures (SVG / PNG) of a scene, its relations, a label's evidence, a model's predictions", long_about = ABOUT, override_usage = USAGE, after_long_help = DETAILS)]
pub struct Args {
    /// Output directory of `htkit preprocess`
    #[arg(long)]
    pub scenes: PathBuf,
    /// Scene id (<split>/<sequence id>, or the bare sequence id when unique)
    #[arg(long)]
    pub scene: Option<String>,
    /// Agent index in the scene (0 is the AGENT)
    #[arg(long)]
    pub agent: Option<usize>,
    /// Draw the 16 relations of one lane vector
    #[arg(long)]
    pub relations: bool,
    /// The lane vector of --relations (default: nearest the agent at t = 0)
    #[arg(long, requires = "relations")]
    pub vector: Option<usize>,
    /// Draw the evidence of the agent's label; optionally a labels directory to compare with
    #[arg(long, num_args = 0..=1, value_name = "LABELS_DIR", conflicts_with_all = ["relations", "model"])]
    pub labels: Option<Option<PathBuf>>,
    /// A model to draw the predictions of: model.onnx, cv or cyra
    #[arg(long, conflicts_with = "relations")]
    pub model: Option<String>,
    /// An `htkit eval` output directory: draw its worst cases
    #[arg(long, conflicts_with_all = ["scene", "relations", "labels"])]
    pub report: Option<PathBuf>,
    /// How many worst cases --report draws
    #[arg(long, default_value_t = 20, requires = "report")]
    pub worst: usize,
    /// Rank --report cases by: fde (largest minFDE) or decision (wrong maneuver, largest minFDE first)
    #[arg(long, value_parser = ["fde", "decision"], default_value = "fde", requires = "report")]
    pub by: String,
    /// Output file (.svg or .png), or the gallery directory of --report
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// TOML file overriding the default thresholds (the labels drawn)
    #[arg(long)]
    pub config: Option<PathBuf>,
}

pub fn run(args: &Args) -> Result<i32> {
    let cfg = super::load_config(args.config.as_deref())?;
    let job = ShowJob {
        scenes: args.scenes.clone(),
        scene: args.scene.clone(),
        agent: args.agent,
        relations: args.relations,
        vector: args.vector,
        labels: args.labels.clone(),
        model: args.model.clone(),
        report: args.report.clone(),
        worst: args.worst,
        by_decision: args.by == "decision",
        out: args.out.clone(),
    };
    show::run(&job, &cfg)
}
