//! Labels on the shared real data: every agent labelled, and six real agents checked by hand
//! against numbers recomputed here from the raw CSV rows and the map XML.

mod common;

use htkit::config::Config;
use htkit::dataset::av1::csv::read_sequence;
use htkit::dataset::av1::xml::read_city_map;
use htkit::label::{AgentLabel, Maneuver, label_scene};
use htkit::scene::{Scene, build_scene};
use std::collections::HashMap;
use std::sync::OnceLock;

fn scenes() -> &'static HashMap<String, (Scene, Vec<AgentLabel>)> {
    static S: OnceLock<HashMap<String, (Scene, Vec<AgentLabel>)>> = OnceLock::new();
    S.get_or_init(|| {
        let cfg = Config::default();
        let maps: HashMap<&str, _> = ["PIT", "MIA"]
            .iter()
            .map(|&c| (c, read_city_map(&common::city_map_file(c), c, cfg.adjacency.overlap_distance).unwrap()))
            .collect();
        let mut out = HashMap::new();
        for f in htkit::util::fs::list_files(&common::csv_dir("numbered_1_to_200"), ".csv").unwrap() {
            let seq = read_sequence(&f).unwrap();
            let s = build_scene(&seq, "numbered_1_to_200", &maps[seq.city.as_str()], &cfg.scene, &cfg.adjacency, "t").unwrap();
            let l = label_scene(&s, &cfg.label);
            out.insert(seq.id.clone(), (s, l));
        }
        out
    })
}

/// Raw CSV rows of one track: (timestamp, x, y), by time.
fn raw_track(seq: &str, track: &str) -> Vec<(f64, f64, f64)> {
    let text = std::fs::read_to_string(common::csv_dir("numbered_1_to_200").join(format!("{seq}.csv"))).unwrap();
    let mut rows: Vec<(f64, f64, f64)> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect::<Vec<_>>())
        .filter(|f| f[1] == track)
        .map(|f| (f[0].parse().unwrap(), f[3].parse().unwrap(), f[4].parse().unwrap()))
        .collect();
    rows.sort_by(|a, b| a.0.total_cmp(&b.0));
    rows
}

/// Timestamps of the sequence (distinct, sorted).
fn raw_times(seq: &str) -> Vec<f64> {
    let text = std::fs::read_to_string(common::csv_dir("numbered_1_to_200").join(format!("{seq}.csv"))).unwrap();
    let mut t: Vec<f64> = text.lines().skip(1).map(|l| l.split(',').next().unwrap().parse().unwrap()).collect();
    t.sort_by(f64::total_cmp);
    t.dedup();
    t
}

/// Central-difference speed over frames f-2..f+2 of a track observed at every frame.
fn raw_speed(rows: &[(f64, f64, f64)], f: usize) -> f64 {
    let (a, b) = (f.saturating_sub(2), (f + 2).min(rows.len() - 1));
    ((rows[b].1 - rows[a].1).hypot(rows[b].2 - rows[a].2)) / (rows[b].0 - rows[a].0)
}

fn label<'a>(seq: &str, track: &str) -> &'a AgentLabel {
    let (_, labels) = &scenes()[seq];
    labels.iter().find(|l| l.track_id == track).unwrap_or_else(|| panic!("{seq}: no agent {track}"))
}

const AV: &str = "00000000-0000-0000-0000-000000000000";

#[test]
fn every_agent_of_every_scene_has_a_label() {
    let s = scenes();
    assert_eq!(s.len(), 194);
    let mut counts: HashMap<Maneuver, usize> = HashMap::new();
    for (scene, labels) in s.values() {
        assert_eq!(labels.len(), scene.agents.len(), "{}", scene.scene_id);
        for (i, l) in labels.iter().enumerate() {
            assert_eq!(l.agent_index, i);
            assert_eq!(l.track_id, scene.agents[i].track_id);
            *counts.entry(l.maneuver).or_default() += 1;
            assert!(l.lane_positive.iter().all(|&v| (v as usize) < scene.vectors.len()));
            assert!(l.lane_positive.windows(2).all(|w| w[0] < w[1]));
        }
    }
    // Real traffic has every class.
    for m in Maneuver::ALL {
        assert!(counts.get(&m).copied().unwrap_or(0) > 10, "{m:?}: {counts:?}");
    }
}

/// Scene 1, the AGENT: the raw speeds (±2 frames) dip from 14.8 to 11.0 m/s, which the first
/// rules read as D; but frame 39 repeats frame 38's position (0 m/s, then a 30 m/s spike) and
/// every 1 s of the future covers 15.3–17.2 m/s: a steady car, I. Cleaning drops the repeat
/// and the robust speed stays within 1 m/s of 15.5.
#[test]
fn scene_1_agent_is_steady_once_its_repeated_position_is_dropped() {
    let track = "00000000-0000-0000-0000-000000070324";
    let raw = raw_track("1", track);
    assert_eq!(raw.len(), 50);
    assert!(raw_speed(&raw, 19) - (20..50).map(|f| raw_speed(&raw, f)).fold(f64::INFINITY, f64::min) > 3.0, "the raw dip");
    assert!((raw[39].1 - raw[38].1).hypot(raw[39].2 - raw[38].2) < 1e-6, "frame 39 repeats frame 38");
    let l = label("1", track);
    assert_eq!(l.measured.cleaned_repeated, 1);
    assert!((l.measured.speed_t0 - 15.5).abs() < 1.0 && (l.measured.min_future_speed - 15.5).abs() < 1.0, "{:?}", l.measured);
    assert_eq!(l.maneuver, Maneuver::Ignore);
}

/// Scene 1, OTHERS ...70303: the AV drives ahead of it, about 19.5 m, in every future frame: F.
#[test]
fn scene_1_other_follows_the_av() {
    let me = raw_track("1", "00000000-0000-0000-0000-000000070303");
    let av = raw_track("1", AV);
    assert_eq!((me.len(), av.len()), (50, 50));
    for f in [20, 35, 49] {
        // Own heading from the displacement over the last 0.4 s; the AV ahead along it.
        let (hx, hy) = (me[f].1 - me[f - 4].1, me[f].2 - me[f - 4].2);
        let n = hx.hypot(hy);
        let (dx, dy) = (av[f].1 - me[f].1, av[f].2 - me[f].2);
        let (lon, lat) = ((dx * hx + dy * hy) / n, (dx * hy - dy * hx) / n);
        assert!(lon > 15.0 && lon < 25.0 && lat.abs() < 1.5, "frame {f}: lon {lon}, lat {lat}");
    }
    let l = label("1", "00000000-0000-0000-0000-000000070303");
    assert_eq!(l.maneuver, Maneuver::Follow);
    assert_eq!(l.measured.follow_share, 1.0);
    let (who, gap) = l.measured.leader.clone().unwrap();
    assert_eq!(who, AV);
    assert!((gap - 19.5).abs() < 0.5, "{gap}");
}

/// Scene 1, OTHERS ...70377: seen once after t = 0: U.
#[test]
fn scene_1_short_track_is_unknown() {
    let t0 = raw_times("1")[19];
    let raw = raw_track("1", "00000000-0000-0000-0000-000000070377");
    assert_eq!(raw.iter().filter(|r| r.0 > t0).count(), 1);
    assert_eq!(label("1", "00000000-0000-0000-0000-000000070377").maneuver, Maneuver::Unknown);
}

/// Scene 31, the AV: moves less than 5 cm over the whole future (3 s): S.
#[test]
fn scene_31_av_stands_still() {
    let raw = raw_track("31", AV);
    let moved = (raw[49].1 - raw[19].1).hypot(raw[49].2 - raw[19].2);
    assert!(moved < 0.05, "{moved}");
    let l = label("31", AV);
    assert_eq!(l.maneuver, Maneuver::Stop);
    assert!(l.measured.stop_duration > 2.9);
}

/// Scene 5, OTHERS ...60242: its nearest lane flips between 9620048 and its right neighbour
/// 9621140 (the map's r_neighbor_id), which the first rules read as a lane change (N). But it
/// drives straight south: its x stays within 0.8 m over its frames while y falls by 40 m.
/// A flip of the nearest lane under a car that does not move sideways is not N: no lane is
/// held for 1 s and the lateral shift stays under 1.5 m. It is I.
#[test]
fn scene_5_other_drives_straight_while_its_nearest_lane_flips() {
    let xml = std::fs::read_to_string(common::city_map_file("MIA")).unwrap();
    let way = &xml[xml.find("lane_id=\"9620048\"").unwrap()..];
    let way = &way[..way.find("</way>").unwrap()];
    assert!(way.contains("k=\"r_neighbor_id\" v=\"9621140\""));
    let raw = raw_track("5", "00000000-0000-0000-0000-000000060242");
    let xs: Vec<f64> = raw.iter().map(|r| r.1).collect();
    let spread = xs.iter().cloned().fold(f64::MIN, f64::max) - xs.iter().cloned().fold(f64::MAX, f64::min);
    assert!(spread < 0.8 && raw[0].2 - raw[raw.len() - 1].2 > 40.0, "x spread {spread}");
    let l = label("5", "00000000-0000-0000-0000-000000060242");
    assert!(l.measured.lane_sequence.windows(2).any(|w| w == [9620048, 9621140]), "{:?}", l.measured.lane_sequence);
    assert!(!l.measured.lane_change && l.measured.lane_change_hold < 1.0 && l.measured.lateral_shift < 1.5, "{:?}", l.measured);
    assert_eq!(l.maneuver, Maneuver::Ignore);
}

/// Scene 2, the AGENT: 7.3 m/s, at least 6.1 m/s throughout, nobody ahead most of the time: I.
#[test]
fn scene_2_agent_ignores() {
    let track = &scenes()["2"].0.agents[0].track_id;
    let raw = raw_track("2", track);
    let v0 = raw_speed(&raw, 19);
    let vmin = (20..50).map(|f| raw_speed(&raw, f)).fold(f64::INFINITY, f64::min);
    assert!(v0 - vmin < 1.5, "v0 {v0}, vmin {vmin}");
    let l = label("2", track);
    assert!(l.measured.follow_share < 0.5);
    assert!(!l.measured.lane_change && l.measured.nudge_offset <= 1.0);
    assert_eq!(l.maneuver, Maneuver::Ignore);
}

/// One row of a gold file of the AV1 shared scenes (the reason, last and quoted, is not needed).
struct Gold {
    sequence: String,
    agent: usize,
    track: String,
    class: Maneuver,
    confidence: String,
}

fn gold(file: &str) -> Vec<Gold> {
    common::read_gold(file)
        .into_iter()
        .map(|g| Gold {
            sequence: g.scene_id.strip_prefix("numbered_1_to_200/").expect("gold scenes are numbered_1_to_200").to_string(),
            agent: usize::try_from(g.agent_index).expect("the AV1 gold files name agents by index"),
            track: g.track_id,
            class: g.class,
            confidence: g.confidence,
        })
        .collect()
}

/// The confusion table (gold row, htkit column) of one gold file's high- and
/// medium-confidence labels, printed with its disagreements; every high-confidence label must
/// be right.
fn score(file: &str, rows: usize) -> [[usize; 6]; 6] {
    let gold = gold(file);
    assert_eq!(gold.len(), rows, "{file}");
    let mut confusion = [[0usize; 6]; 6];
    let mut wrong = Vec::new();
    for g in gold.iter().filter(|g| g.confidence != "low") {
        let (scene, labels) = &scenes()[&g.sequence];
        assert_eq!(scene.agents[g.agent].track_id, g.track, "{file} row {}/{}", g.sequence, g.agent);
        let got = labels[g.agent].maneuver;
        confusion[g.class as usize][got as usize] += 1;
        if got != g.class {
            wrong.push(format!(
                "{}/{} ({}): gold {}, htkit {} ({})",
                g.sequence,
                g.agent,
                g.confidence,
                g.class.letter(),
                got.letter(),
                labels[g.agent].rule.name()
            ));
            assert!(g.confidence != "high", "{file}: a high-confidence label is wrong: {}", wrong.last().unwrap());
        }
    }
    let judged: usize = confusion.iter().flatten().sum();
    let agree: usize = (0..6).map(|c| confusion[c][c]).sum();
    println!("{file}: gold \\ htkit  {}", Maneuver::LETTERS.join("  "));
    for m in Maneuver::ALL {
        println!("{:>12}  {}", m.letter(), confusion[m as usize].map(|n| format!("{n:>2}")).join(" "));
    }
    println!("agreement {agree}/{judged}; disagreements:\n{}", wrong.join("\n"));
    assert!(agree as f64 >= 0.95 * judged as f64, "{file}: agreement {agree}/{judged}:\n{}", wrong.join("\n"));
    confusion
}

/// The judge (docs/reference.md §4.7): the hand-checked gold labels of the shared AV1 scenes,
/// judged by eye from pictures of the real motion, `gold.csv` and `gold_targeted.csv` (agents
/// chosen as likely N, D and F cases). On the high- and medium-confidence labels of each:
/// agreement at least 95 % and every high-confidence label right; over both, recall at least
/// 90 % for S, F, I and N (issue #35's N goal; #23 asked 80 %) and at least 80 % for D. Prints the confusion tables
/// (`cargo test --release --test label_real gold -- --nocapture`).
#[test]
fn labels_agree_with_the_gold_sets() {
    let a = score("gold.csv", 90);
    let b = score("gold_targeted.csv", 36);
    for (m, floor) in
        [(Maneuver::Stop, 0.9), (Maneuver::Follow, 0.9), (Maneuver::Nudge, 0.9), (Maneuver::Decelerate, 0.8), (Maneuver::Ignore, 0.9)]
    {
        let (hit, support) =
            (a[m as usize][m as usize] + b[m as usize][m as usize], a[m as usize].iter().chain(&b[m as usize]).sum::<usize>());
        assert!(hit as f64 >= floor * support as f64, "recall of {}: {hit}/{support} (floor {floor})", m.letter());
    }
}

/// The fresh AV1 set (`gold_fresh.csv`: 36 real validation sequences of another source, irregular
/// ticks common; rules were never tuned on it when it was shared): its scenes, labelled.
fn fresh_scenes() -> HashMap<String, (Scene, Vec<AgentLabel>)> {
    let cfg = Config::default();
    let maps: HashMap<&str, _> =
        ["PIT", "MIA"].iter().map(|&c| (c, read_city_map(&common::city_map_file(c), c, cfg.adjacency.overlap_distance).unwrap())).collect();
    let mut out = HashMap::new();
    for f in htkit::util::fs::list_files(&common::csv_dir("fresh"), ".csv").unwrap() {
        let seq = read_sequence(&f).unwrap();
        let s = build_scene(&seq, "fresh", &maps[seq.city.as_str()], &cfg.scene, &cfg.adjacency, "t").unwrap();
        let l = label_scene(&s, &cfg.label);
        out.insert(format!("fresh/{}", seq.id), (s, l));
    }
    out
}

/// `gold_fresh.csv`'s high- and medium-confidence labels (93; matched by track id, the two rows
/// outside the 100 m ROI not scored): the confusion table and per-class recall printed
/// (`cargo test --release --test label_real fresh -- --nocapture`). Issue #35 asks 95 % with
/// every high label right; labels v4 reach 90 of 93 (96.8 %) with every high row right, and this
/// asserts that: a change that loses a fresh agent fails here. Every lane change of the set is
/// found (N recall 6 of 6; at least 90 % asserted, the goal). The three misses are
/// medium: a brake to a short creep read as S, lanes fanning out under a straight car read as N,
/// a right turn easing off read as D.
#[test]
fn labels_on_the_fresh_gold_set_keep_their_floor() {
    let scenes = fresh_scenes();
    let gold = common::read_gold("gold_fresh.csv");
    assert_eq!(gold.len(), 103);
    let (mut confusion, mut outside, mut wrong_high) = ([[0usize; 6]; 6], 0, Vec::new());
    let mut wrong = Vec::new();
    for g in gold.iter().filter(|g| g.confidence != "low") {
        let (scene, labels) = &scenes[&g.scene_id];
        let Some(a) = scene.agents.iter().position(|a| a.track_id == g.track_id) else {
            outside += 1;
            continue;
        };
        let got = labels[a].maneuver;
        confusion[g.class as usize][got as usize] += 1;
        if got != g.class {
            let line = format!(
                "{} {} ({}): gold {}, htkit {} ({})",
                g.scene_id,
                g.track_id,
                g.confidence,
                g.class.letter(),
                got.letter(),
                labels[a].rule.name()
            );
            if g.confidence == "high" {
                wrong_high.push(line.clone());
            }
            wrong.push(line);
        }
    }
    let judged: usize = confusion.iter().flatten().sum();
    let agree: usize = (0..6).map(|c| confusion[c][c]).sum();
    println!("gold_fresh.csv: gold \\ htkit  {}", Maneuver::LETTERS.join("  "));
    for m in Maneuver::ALL {
        let row = confusion[m as usize];
        let support: usize = row.iter().sum();
        println!("{:>12}  {}   recall {}/{support}", m.letter(), row.map(|n| format!("{n:>2}")).join(" "), row[m as usize]);
    }
    println!("agreement {agree}/{judged}; disagreements:\n{}", wrong.join("\n"));
    assert_eq!(outside, 0, "every high/medium row's track is in its scene (the NOT SCORED rows are low)");
    assert_eq!(judged, 93);
    assert!(agree >= 90, "gold_fresh.csv: agreement {agree}/{judged} below the floor of labels v4 (90):\n{}", wrong.join("\n"));
    let n = confusion[Maneuver::Nudge as usize];
    let n_support: usize = n.iter().sum();
    assert!(
        n[Maneuver::Nudge as usize] as f64 >= 0.9 * n_support as f64,
        "N recall {}/{n_support} below 90 %",
        n[Maneuver::Nudge as usize]
    );
    assert!(wrong_high.is_empty(), "high-confidence rows wrong:\n{}", wrong_high.join("\n"));
}
