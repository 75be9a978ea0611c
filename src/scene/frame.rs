//! The scene frame's x-axis: the AGENT's heading at t = 0 (docs/reference.md §3.1, §6.1).

use crate::config::SceneConfig;
use crate::map::LaneMap;
use crate::sequence::Track;
use crate::util::geometry::{dist, heading_difference};

/// Where the heading of the scene frame came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HeadingSource {
    /// The dataset's own heading (Argoverse 2's `heading` column): it agrees with the
    /// displacement within `scene.dataset_heading_max_deviation_deg`, or the AGENT moved less
    /// than 1 m.
    Dataset,
    /// Displacement from the latest earlier observed position at least 1 m away.
    Displacement,
    /// The AGENT moved less than 1 m: heading of the nearest lane vector within 3 m.
    Lane,
    /// Neither: the city x-axis.
    CityAxis,
}

impl HeadingSource {
    pub fn name(self) -> &'static str {
        match self {
            HeadingSource::Dataset => "dataset",
            HeadingSource::Displacement => "displacement",
            HeadingSource::Lane => "lane",
            HeadingSource::CityAxis => "city_axis",
        }
    }

    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "dataset" => Some(HeadingSource::Dataset),
            "displacement" => Some(HeadingSource::Displacement),
            "lane" => Some(HeadingSource::Lane),
            "city_axis" => Some(HeadingSource::CityAxis),
            _ => None,
        }
    }
}

/// The AGENT's heading at t = 0 in the city frame (radians) and where it came from.
/// `t0` is the step of t = 0.
///
/// With a heading of the dataset's own (Argoverse 2), that heading where it agrees with the
/// displacement heading within `cfg.dataset_heading_max_deviation_deg`, or where there is no
/// displacement heading (the AGENT moved less than `heading_min_displacement`: no motion
/// contradicts it); the displacement heading where they disagree. Without one, the
/// displacement heading, else the nearest lane's, else the city x-axis.
pub fn agent_heading(agent: &Track, t0: usize, map: &LaneMap, cfg: &SceneConfig) -> (f64, HeadingSource) {
    let p0 = agent.pos[t0];
    let displacement = displacement_heading(agent, t0, cfg.heading_min_displacement);
    if let Some(own) = agent.heading.as_ref().map(|h| h[t0]).filter(|h| h.is_finite()) {
        match displacement {
            Some(d) if heading_difference(own, d) > cfg.dataset_heading_max_deviation_deg.to_radians() => {
                return (d, HeadingSource::Displacement);
            }
            _ => return (own, HeadingSource::Dataset),
        }
    }
    if let Some(theta) = displacement {
        return (theta, HeadingSource::Displacement);
    }
    if let Some((g, _)) = map.nearest_segment(p0, cfg.heading_lane_radius) {
        let (a, b) = map.segment(g);
        return ((b[1] - a[1]).atan2(b[0] - a[0]), HeadingSource::Lane);
    }
    (0.0, HeadingSource::CityAxis)
}

/// Heading of the displacement to t = 0 from the latest earlier observed history position at
/// least `min_displacement` away; `t0` is the step of t = 0.
pub fn displacement_heading(track: &Track, t0: usize, min_displacement: f64) -> Option<f64> {
    let p0 = track.pos[t0];
    (0..t0)
        .rev()
        .filter(|&f| track.valid[f])
        .map(|f| track.pos[f])
        .find(|&p| dist(p, p0) >= min_displacement)
        .map(|p| (p0[1] - p[1]).atan2(p0[0] - p[0]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sequence::ObjectClass;

    fn track(points: &[(usize, [f64; 2])]) -> Track {
        Track::from_fn("a", ObjectClass::Agent, 50, |f| points.iter().find(|p| p.0 == f).map(|p| p.1))
    }

    #[test]
    fn heading_uses_latest_position_at_least_one_metre_away() {
        // Frame 18 is only 0.5 m behind; frame 17 is 1 m behind, due west.
        let t = track(&[(10, [0.0, -5.0]), (17, [9.0, 0.0]), (18, [9.5, 0.0]), (19, [10.0, 0.0])]);
        let h = displacement_heading(&t, 19, 1.0).unwrap();
        assert!(h.abs() < 1e-12, "heading east, got {h}");
        // Frame 17 missing: the latest earlier observed position ≥ 1 m away is frame 10.
        let t = track(&[(10, [10.0, -5.0]), (18, [10.0, -0.5]), (19, [10.0, 0.0])]);
        let h = displacement_heading(&t, 19, 1.0).unwrap();
        assert!((h - std::f64::consts::FRAC_PI_2).abs() < 1e-12, "heading north, got {h}");
        // Never 1 m away: no displacement heading.
        let t = track(&[(0, [10.0, -0.9]), (19, [10.0, 0.0])]);
        assert_eq!(displacement_heading(&t, 19, 1.0), None);
    }

    #[test]
    fn a_dataset_heading_is_taken_where_it_agrees_with_the_motion() {
        let map = crate::map::LaneMap::build("X".into(), "toy".into(), Vec::new(), &[], 1.0, Default::default(), Vec::new());
        let cfg = SceneConfig::default();
        // Moving due east (displacement heading 0).
        let mut t = track(&[(17, [8.0, 0.0]), (18, [9.0, 0.0]), (19, [10.0, 0.0])]);
        assert_eq!(agent_heading(&t, 19, &map, &cfg), (0.0, HeadingSource::Displacement), "no own heading: §3.1");
        // 29° off: the dataset's own heading is kept.
        let own = 29f64.to_radians();
        t.heading = Some(vec![own; 50]);
        assert_eq!(agent_heading(&t, 19, &map, &cfg), (own, HeadingSource::Dataset));
        // 31° off, or reversed: the displacement heading.
        for bad in [31f64.to_radians(), std::f64::consts::PI, -2.0] {
            t.heading = Some(vec![bad; 50]);
            assert_eq!(agent_heading(&t, 19, &map, &cfg), (0.0, HeadingSource::Displacement), "{bad}");
        }
        // Standing still: no motion contradicts the dataset's heading.
        let mut still = track(&[(18, [10.0, 0.0]), (19, [10.0, 0.0])]);
        still.heading = Some(vec![2.5; 50]);
        assert_eq!(agent_heading(&still, 19, &map, &cfg), (2.5, HeadingSource::Dataset));
        // A non-finite own heading is not one.
        still.heading = Some(vec![f64::NAN; 50]);
        assert_eq!(agent_heading(&still, 19, &map, &cfg), (0.0, HeadingSource::CityAxis));
    }
}
