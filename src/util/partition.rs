//! `--partition i/n`: which shards of an output one process of n handles (a Slurm array task,
//! a Kubernetes Indexed Job); the n together cover each shard once.

/// `--partition i/n`: this process handles the shards whose index is i modulo n.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Partition {
    pub index: usize,
    pub count: usize,
}

impl Partition {
    pub const WHOLE: Partition = Partition { index: 0, count: 1 };

    pub fn parse(s: &str) -> std::result::Result<Partition, String> {
        let (i, n) = s.split_once('/').ok_or_else(|| format!("--partition `{s}`: expected i/n, e.g. 0/4"))?;
        let index: usize = i.trim().parse().map_err(|_| format!("--partition `{s}`: `{i}` is not a number"))?;
        let count: usize = n.trim().parse().map_err(|_| format!("--partition `{s}`: `{n}` is not a number"))?;
        if count == 0 || index >= count {
            return Err(format!("--partition `{s}`: expected 0 <= i < n"));
        }
        Ok(Partition { index, count })
    }

    pub fn includes(&self, shard: usize) -> bool {
        shard % self.count == self.index
    }

    /// File-name suffix of per-partition outputs (summary, rejection list): empty for a whole run.
    pub fn suffix(&self) -> String {
        if self.count == 1 { String::new() } else { format!(".part-{}-of-{}", self.index, self.count) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn partitions_split_shards_stably() {
        let p = Partition::parse("1/3").unwrap();
        let mine: Vec<usize> = (0..8).filter(|&s| p.includes(s)).collect();
        assert_eq!(mine, [1, 4, 7]);
        assert_eq!(p.suffix(), ".part-1-of-3");
        assert!(Partition::parse("3/3").is_err());
        assert!(Partition::parse("a/3").is_err());
        assert!(Partition::parse("1").is_err());
        assert_eq!(Partition::WHOLE.suffix(), "");
    }
}
