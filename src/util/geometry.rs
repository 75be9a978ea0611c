//! Plane geometry shared by the stages: the scene frame and small vector helpers.

use std::f64::consts::PI;

/// The scene frame of docs/reference.md §3: origin at the AGENT's t = 0 position, x-axis along its heading.
/// `theta` is the heading in the city frame (radians, counter-clockwise from the city x-axis).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SceneFrame {
    pub origin: [f64; 2],
    pub theta: f64,
    cos: f64,
    sin: f64,
}

impl SceneFrame {
    pub fn new(origin: [f64; 2], theta: f64) -> Self {
        SceneFrame { origin, theta, cos: theta.cos(), sin: theta.sin() }
    }

    /// City coordinates to scene coordinates.
    #[inline]
    pub fn to_scene(&self, p: [f64; 2]) -> [f64; 2] {
        let dx = p[0] - self.origin[0];
        let dy = p[1] - self.origin[1];
        [self.cos * dx + self.sin * dy, -self.sin * dx + self.cos * dy]
    }

    /// A city-frame vector (a velocity) in the scene frame: rotated, not translated.
    #[inline]
    pub fn rotate_to_scene(&self, v: [f64; 2]) -> [f64; 2] {
        [self.cos * v[0] + self.sin * v[1], -self.sin * v[0] + self.cos * v[1]]
    }

    /// Scene coordinates back to city coordinates.
    #[inline]
    pub fn to_city(&self, p: [f64; 2]) -> [f64; 2] {
        [self.origin[0] + self.cos * p[0] - self.sin * p[1], self.origin[1] + self.sin * p[0] + self.cos * p[1]]
    }

    /// A city-frame heading expressed in the scene frame, wrapped to (-π, π].
    pub fn heading_to_scene(&self, heading: f64) -> f64 {
        wrap_angle(heading - self.theta)
    }
}

/// Wraps an angle to (-π, π].
pub fn wrap_angle(a: f64) -> f64 {
    // Differences of two headings are within (-2π, 2π]: skip the costly remainder then.
    let mut a = if a.abs() <= 2.0 * PI { a } else { a % (2.0 * PI) };
    if a > PI {
        a -= 2.0 * PI;
    } else if a <= -PI {
        a += 2.0 * PI;
    }
    a
}

/// Absolute difference of two headings, in [0, π].
pub fn heading_difference(a: f64, b: f64) -> f64 {
    wrap_angle(a - b).abs()
}

#[inline]
pub fn dist2(a: [f64; 2], b: [f64; 2]) -> f64 {
    let dx = a[0] - b[0];
    let dy = a[1] - b[1];
    dx * dx + dy * dy
}

#[inline]
pub fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    dist2(a, b).sqrt()
}

/// Distance from point `p` to the segment `a`–`b`.
pub fn point_segment_distance(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 { (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0) } else { 0.0 };
    dist(p, [a[0] + t * dx, a[1] + t * dy])
}

/// Signed lateral offset of `p` from the directed segment `a`→`b` (positive to the left).
pub fn signed_lateral_offset(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len = (dx * dx + dy * dy).sqrt();
    if len == 0.0 {
        return dist(p, a);
    }
    (dx * (p[1] - a[1]) - dy * (p[0] - a[0])) / len
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scene_frame_round_trips_and_rotates() {
        let f = SceneFrame::new([10.0, 20.0], PI / 2.0);
        // One metre north of the origin is one metre ahead (+x) in a frame heading north.
        let p = f.to_scene([10.0, 21.0]);
        assert!((p[0] - 1.0).abs() < 1e-12 && p[1].abs() < 1e-12);
        // One metre west is one metre to the left (+y).
        let q = f.to_scene([9.0, 20.0]);
        assert!(q[0].abs() < 1e-12 && (q[1] - 1.0).abs() < 1e-12);
        let back = f.to_city([3.0, -4.0]);
        let again = f.to_scene(back);
        assert!((again[0] - 3.0).abs() < 1e-12 && (again[1] + 4.0).abs() < 1e-12);
        assert!((f.heading_to_scene(PI) - PI / 2.0).abs() < 1e-12);
    }

    #[test]
    fn angles_wrap() {
        assert!((heading_difference(3.0, -3.0) - (2.0 * PI - 6.0)).abs() < 1e-12);
        assert!((wrap_angle(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(-PI) - PI).abs() < 1e-12);
    }

    #[test]
    fn point_segment_distances() {
        assert_eq!(point_segment_distance([0.0, 1.0], [-1.0, 0.0], [1.0, 0.0]), 1.0);
        assert_eq!(point_segment_distance([3.0, 4.0], [0.0, 0.0], [0.0, 0.0]), 5.0);
        assert_eq!(point_segment_distance([4.0, 4.0], [0.0, 0.0], [1.0, 0.0]), 5.0);
        assert_eq!(signed_lateral_offset([0.5, -2.0], [0.0, 0.0], [1.0, 0.0]), -2.0);
    }
}
