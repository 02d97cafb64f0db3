//! `samples = "auto"`: a run in rounds that stops once every criterion is decided.
//!
//! Contract: [`run_rounds`] integrates the variants in rounds that extend one index
//! sequence — `0..N1`, `N1..N2`, … with `N1 = initial_samples` and each round doubling the
//! total, the last one cut at `max_samples` — and after each round judges every criterion
//! on all variants so far. It stops after the first round at which every criterion is
//! PASS or FAIL at the *stopping confidence* (below), or when `max_samples` is reached.
//! A variant's draws and results depend only on (seed, index), so the output equals a
//! fixed-size run of the final N, variant for variant and bit for bit; only
//! [`RunOutput::rounds`] records that it was reached in rounds.
//!
//! Repeated looks at accumulating data inflate the chance of a wrong decision: with K
//! looks each at confidence c, a criterion can be declared decided on a chance excursion
//! at any of them, with up to K·(1 − c) probability in the worst case. The stopping rule
//! therefore splits each criterion's error budget evenly over the K rounds the plan can
//! take (Bonferroni): a round stops the run only when every criterion is decided at
//! `c' = 1 − (1 − c)/K`, so the probability that a run stops early on a wrong verdict of
//! a criterion is at most `1 − c`. The verdicts reported are those of the final sample at
//! each criterion's own confidence — the same as a fixed-N run of that size — and a
//! verdict decided at `c'` is decided (the same way) at `c < c'`, since the bounds at `c`
//! are narrower. A run that reaches `max_samples` reports the fixed-N verdicts of
//! `max_samples`; the decision to continue was data-dependent, so their error rate is
//! not exactly the nominal one (bounded by `2(1 − c)` by the same union argument).

pub use super::output::{Round, RoundVerdict, Rounds};
use super::output::{RunError, RunOutput};
use super::range::{self, Backend, Checkpoint};
use crate::analysis;
use crate::stats::Verdict;
use crate::study::Study;

/// The cumulative sample sizes of the rounds: `initial`, doubling, the last cut at `max`.
pub fn round_sizes(initial: u64, max: u64) -> Vec<u64> {
    let mut sizes = vec![initial.min(max).max(1)];
    while let Some(&last) = sizes.last() {
        if last >= max {
            break;
        }
        sizes.push(last.saturating_mul(2).min(max));
    }
    sizes
}

/// Runs an auto-sampled study (see the module contract). `study.samples` is
/// `max_samples` throughout (what the draws may depend on, what the memory check and the
/// checkpoint see); the output's `study.samples` is the final N.
///
/// # Errors
/// As [`range::run_range`].
pub fn run_rounds(
    study: Study,
    engine: &Backend,
    progress: &(dyn Fn(u64, u64) + Sync),
    checkpoint: Option<&Checkpoint>,
) -> Result<RunOutput, RunError> {
    let Some(auto) = study.auto_samples else {
        let n = study.samples;
        return range::run_range(study, engine, progress, checkpoint, 0..n);
    };
    let sizes = round_sizes(auto.initial, auto.max);
    let k = sizes.len();
    let stop_criteria: Vec<_> = study
        .criteria
        .iter()
        .map(|c| {
            let mut c = c.clone();
            c.confidence = 1.0 - (1.0 - c.confidence) / k as f64;
            c
        })
        .collect();
    let speeds = study.speeds_camshaft_rpm.len() as u64;
    let mut checkpoint = checkpoint.cloned();
    let mut acc: Option<RunOutput> = None;
    let mut rounds = Vec::new();
    let mut stopped = "max_samples";
    let mut first = 0;
    for &n in &sizes {
        let offset = first * speeds;
        let tick = |d: u64, t: u64| progress(offset + d, offset + t);
        let part = range::run_range(study.clone(), engine, &tick, checkpoint.as_ref(), first..n)?;
        // Later rounds add chunks to the same checkpoint folder instead of clearing it.
        if let Some(c) = checkpoint.as_mut() {
            c.resume = true;
        }
        let out = match acc.take() {
            None => part,
            Some(mut a) => {
                a.variants.extend(part.variants);
                for (all, r) in a.results.iter_mut().zip(part.results) {
                    all.extend(r);
                }
                a.run_time_s += part.run_time_s;
                a.resumed_variants += part.resumed_variants;
                a
            }
        };
        let mut judged = out;
        judged.study.samples = n;
        let at_c = analysis::judge_criteria(&judged, &judged.study.criteria);
        let at_stop = analysis::judge_criteria(&judged, &stop_criteria);
        let decided = at_stop.iter().all(|c| c.verdict != Verdict::Inconclusive);
        rounds.push(Round {
            samples: n,
            criteria: at_c
                .iter()
                .zip(&at_stop)
                .map(|(a, s)| RoundVerdict {
                    name: a.criterion.name.clone(),
                    verdict: a.verdict,
                    stop_verdict: s.verdict,
                    stop_confidence: s.criterion.confidence,
                })
                .collect(),
        });
        acc = Some(judged);
        first = n;
        if decided {
            stopped = "decided";
            break;
        }
    }
    let mut out = acc.ok_or_else(|| RunError::Backend("no round was run".into()))?;
    out.rounds = Some(Rounds {
        initial_samples: auto.initial,
        max_samples: auto.max,
        planned_rounds: k,
        stopped,
        final_samples: out.study.samples,
        rounds,
    });
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::round_sizes;

    #[test]
    fn rounds_double_and_stop_at_the_maximum() {
        assert_eq!(round_sizes(256, 2000), vec![256, 512, 1024, 2000]);
        assert_eq!(round_sizes(100, 100), vec![100]);
        assert_eq!(round_sizes(500, 300), vec![300]);
    }
}
