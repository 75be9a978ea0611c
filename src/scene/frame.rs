//! The scene frame's x-axis: the AGENT's heading at t = 0 (docs/reference.md §3.1).

use crate::config::SceneConfig;
use crate::map::LaneMap;
use crate::sequence::Track;
use crate::util::geometry::dist;

/// Where the heading of the scene frame came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HeadingSource {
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
            HeadingSource::Displacement => "displacement",
            HeadingSource::Lane => "lane",
            HeadingSource::CityAxis => "city_axis",
        }
    }

    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "displacement" => Some(HeadingSource::Displacement),
            "lane" => Some(HeadingSource::Lane),
            "city_axis" => Some(HeadingSource::CityAxis),
            _ => None,
        }
    }
}

/// The AGENT's heading at t = 0 in the city frame (radians) and where it came from.
/// `t0` is the step of t = 0.
pub fn agent_heading(agent: &Track, t0: usize, map: &LaneMap, cfg: &SceneConfig) -> (f64, HeadingSource) {
    let p0 = agent.pos[t0];
    if let Some(theta) = displacement_heading(agent, t0, cfg.heading_min_displacement) {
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
}
