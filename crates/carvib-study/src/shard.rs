//! Which shard of a study this process runs: from `--shard K/N` or from a job array's
//! environment (Slurm, Kubernetes Indexed Jobs). docs/studies.md.
use std::num::ParseIntError;

/// Why the shard could not be read from `--shard` or from the environment.
#[derive(Debug, thiserror::Error)]
pub enum ShardError {
    #[error("--shard {given}: expected K/N, e.g. 0/4")]
    NotKOverN { given: String },
    #[error("--shard {given}: {part} is not a number")]
    NotANumber {
        given: String,
        part: &'static str,
        #[source]
        source: ParseIntError,
    },
    #[error("--shard {given}: expected 0 <= K < N")]
    OutOfRange { given: String },
    #[error("{var}={value}: not a number")]
    VarNotANumber {
        var: &'static str,
        value: String,
        #[source]
        source: ParseIntError,
    },
    #[error("CARVIB_SHARDS=0: expected the number of shards (>= 1)")]
    ZeroShards,
    #[error("CARVIB_SHARDS={shards} is set but neither SLURM_ARRAY_TASK_ID nor JOB_COMPLETION_INDEX (which shard is this?): run inside a job array, or pass --shard K/{shards}")]
    NoIndex { shards: usize },
    #[error("{var}={index} is set (a job array) but CARVIB_SHARDS is not: set it to the number of shards (deploy/slurm/study.sbatch and deploy/k8s do), or pass --shard {index}/N — the count is not taken from the array, which a resubmitted task makes 1")]
    NoCount { var: &'static str, index: usize },
    #[error("{var}={index} is not below CARVIB_SHARDS={shards}: the array's indices must be 0..{shards}-1 (e.g. --array=0-{last})", last = shards - 1)]
    IndexTooLarge {
        var: &'static str,
        index: usize,
        shards: usize,
    },
}

/// `K/N` (0-based shard K of N), as given to `--shard`.
pub fn parse_shard(s: &str) -> Result<(usize, usize), ShardError> {
    let (k, n) = s.split_once('/').ok_or_else(|| ShardError::NotKOverN {
        given: s.to_string(),
    })?;
    let num = |part: &'static str, v: &str| {
        v.trim()
            .parse::<usize>()
            .map_err(|source| ShardError::NotANumber {
                given: s.to_string(),
                part,
                source,
            })
    };
    let (k, n) = (num("K", k)?, num("N", n)?);
    if n == 0 || k >= n {
        return Err(ShardError::OutOfRange {
            given: s.to_string(),
        });
    }
    Ok((k, n))
}

/// The shard from the job array's environment, if any: K is the array index
/// (SLURM_ARRAY_TASK_ID, or JOB_COMPLETION_INDEX of a Kubernetes Indexed Job) and N is
/// CARVIB_SHARDS. N is never inferred from the array: a task resubmitted alone
/// (`sbatch --array=2 …`) is an array of one task and would otherwise run the whole study.
pub fn shard_from_env() -> Result<Option<(usize, usize)>, ShardError> {
    shard_from(|n| std::env::var(n).ok())
}

/// [`shard_from_env`] over any variable lookup (`var` returns a variable's value).
pub fn shard_from(
    var: impl Fn(&str) -> Option<String>,
) -> Result<Option<(usize, usize)>, ShardError> {
    let var = |n: &str| var(n).filter(|v| !v.is_empty());
    let num = |n: &'static str, v: &str| -> Result<usize, ShardError> {
        v.trim()
            .parse()
            .map_err(|source| ShardError::VarNotANumber {
                var: n,
                value: v.to_string(),
                source,
            })
    };
    let index = match (var("SLURM_ARRAY_TASK_ID"), var("JOB_COMPLETION_INDEX")) {
        (Some(id), _) => Some(("SLURM_ARRAY_TASK_ID", num("SLURM_ARRAY_TASK_ID", &id)?)),
        (None, Some(idx)) => Some(("JOB_COMPLETION_INDEX", num("JOB_COMPLETION_INDEX", &idx)?)),
        (None, None) => None,
    };
    let shards = match var("CARVIB_SHARDS") {
        Some(n) => {
            let n = num("CARVIB_SHARDS", &n)?;
            if n == 0 {
                return Err(ShardError::ZeroShards);
            }
            Some(n)
        }
        None => None,
    };
    match (index, shards) {
        (None, None) => Ok(None),
        (None, Some(shards)) => Err(ShardError::NoIndex { shards }),
        (Some((var, index)), None) => Err(ShardError::NoCount { var, index }),
        (Some((var, index)), Some(shards)) if index >= shards => {
            Err(ShardError::IndexTooLarge { var, index, shards })
        }
        (Some((_, k)), Some(n)) => Ok(Some((k, n))),
    }
}

/// Seconds, minutes or hours, whichever reads better (progress lines).
pub fn fmt_duration(s: f64) -> String {
    if s >= 3600.0 {
        format!("{:.1} h", s / 3600.0)
    } else if s >= 60.0 {
        format!("{:.1} min", s / 60.0)
    } else {
        format!("{s:.1} s")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shard_flag_and_environment() {
        assert_eq!(parse_shard("2/4").unwrap(), (2, 4));
        assert_eq!(
            parse_shard("4/4").unwrap_err().to_string(),
            "--shard 4/4: expected 0 <= K < N"
        );
        assert!(matches!(
            parse_shard("x/4"),
            Err(ShardError::NotANumber { part: "K", .. })
        ));
        let env = |pairs: &'static [(&'static str, &'static str)]| {
            move |n: &str| pairs.iter().find(|p| p.0 == n).map(|p| p.1.to_string())
        };
        assert_eq!(shard_from(env(&[])).unwrap(), None);
        assert_eq!(
            shard_from(env(&[
                ("JOB_COMPLETION_INDEX", "1"),
                ("CARVIB_SHARDS", "3")
            ]))
            .unwrap(),
            Some((1, 3))
        );
        assert_eq!(
            shard_from(env(&[("SLURM_ARRAY_TASK_ID", "3"), ("CARVIB_SHARDS", "3")]))
                .unwrap_err()
                .to_string(),
            "SLURM_ARRAY_TASK_ID=3 is not below CARVIB_SHARDS=3: the array's indices must be 0..3-1 (e.g. --array=0-2)"
        );
        assert!(matches!(
            shard_from(env(&[("SLURM_ARRAY_TASK_ID", "2")])),
            Err(ShardError::NoCount { index: 2, .. })
        ));
        assert_eq!(fmt_duration(90.0), "1.5 min");
    }
}
