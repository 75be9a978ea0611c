//! The maneuver classes of paper Table 2, in the model contract's order S N D F I U: what
//! `htkit label` assigns, what a model's `maneuver_probabilities` are indexed by, and what the
//! decision metrics count. Written once here; everything else derives the order from it.

/// Maneuver classes in the model-contract order S N D F I U.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Maneuver {
    /// Yield + stop.
    Stop,
    /// Yield + nudge / lane change.
    Nudge,
    /// Yield + decrease speed.
    Decelerate,
    Follow,
    Ignore,
    Unknown,
}

impl Maneuver {
    pub const ALL: [Maneuver; 6] =
        [Maneuver::Stop, Maneuver::Nudge, Maneuver::Decelerate, Maneuver::Follow, Maneuver::Ignore, Maneuver::Unknown];

    pub fn code(self) -> i8 {
        self as i8
    }

    /// The letters, in this order: the one place the class order is written.
    pub const LETTERS: [&'static str; 6] = ["S", "N", "D", "F", "I", "U"];

    /// The classes a decision metric judges: all but U.
    pub const JUDGED: [Maneuver; 5] = [Maneuver::Stop, Maneuver::Nudge, Maneuver::Decelerate, Maneuver::Follow, Maneuver::Ignore];

    pub fn letter(self) -> &'static str {
        Maneuver::LETTERS[self as usize]
    }

    /// Paper Table 2's words for the class.
    pub fn name(self) -> &'static str {
        match self {
            Maneuver::Stop => "yield + stop",
            Maneuver::Nudge => "yield + nudge / lane change",
            Maneuver::Decelerate => "yield + decrease speed",
            Maneuver::Follow => "follow",
            Maneuver::Ignore => "ignore",
            Maneuver::Unknown => "unknown",
        }
    }

    pub fn from_letter(s: &str) -> Option<Maneuver> {
        Maneuver::ALL.iter().copied().find(|m| m.letter() == s)
    }

    /// Yield = S ∪ N ∪ D.
    pub fn is_yield(self) -> bool {
        matches!(self, Maneuver::Stop | Maneuver::Nudge | Maneuver::Decelerate)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_letters_and_yield_follow_the_contract_order() {
        let letters: Vec<&str> = Maneuver::ALL.iter().map(|m| m.letter()).collect();
        assert_eq!(letters.concat(), "SNDFIU");
        for (i, m) in Maneuver::ALL.iter().enumerate() {
            assert_eq!(m.code() as usize, i);
            assert_eq!(Maneuver::from_letter(m.letter()), Some(*m));
        }
        assert_eq!(Maneuver::from_letter("X"), None);
        assert_eq!(&Maneuver::ALL[..5], &Maneuver::JUDGED);
        let yields: Vec<bool> = Maneuver::ALL.iter().map(|m| m.is_yield()).collect();
        assert_eq!(yields, [true, true, true, false, false, false]);
    }
}
