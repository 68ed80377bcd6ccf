//! Checks a record before anything is fitted to it, and prepares it.
//!
//! Errors name the segment, the channel and the time range: a missing
//! input or every output unknown to the model, lengths that disagree, NaN
//! or infinite samples, clipping (runs of at least 5 samples at exactly the
//! channel's maximum or minimum, 0.2 % of the record or more: a continuous
//! signal repeats its extreme value only when a converter saturates), a
//! constant channel, or a record shorter than three periods of the lowest
//! resonance. Channels the model does not predict are left out with a
//! warning. Owns the checks; it must not fit.

use super::{Dataset, IdentifyError};
use crate::model::StateSpace;

/// A measured channel the model predicts, shared by every segment.
#[derive(Clone, Debug, PartialEq)]
pub struct Channel {
    /// The model's column name, e.g. `voltage_v`.
    pub name: String,
    pub quantity: String,
    pub harvester: usize,
    /// Index into the model's outputs.
    pub output: usize,
}

/// A checked segment.
#[derive(Clone, Debug)]
pub struct Prepared {
    pub source: Dataset,
    /// Per channel of the segment: (index into the channel list, values).
    pub channels: Vec<(usize, Vec<f64>)>,
}

pub const PERIODS: f64 = 3.0;

/// The channel list, the checked segments and the warnings.
pub type Checked = (Vec<Channel>, Vec<Prepared>, Vec<String>);

pub fn prepare(
    ss: &StateSpace,
    segments: &[Dataset],
    lowest_hz: f64,
) -> Result<Checked, IdentifyError> {
    if segments.is_empty() {
        return Err(IdentifyError::NoSegments);
    }
    let mut channels: Vec<Channel> = Vec::new();
    let mut prepared = Vec::new();
    let mut warnings = Vec::new();
    for (s, d) in segments.iter().enumerate() {
        check_segment(s, d, lowest_hz)?;
        let mut used = Vec::new();
        for m in &d.outputs {
            if ss.inputs() > 1 && super::joint::is_input(&m.quantity) {
                // Another wheel's base motion: an input of a joint fit.
                check_values(s, d, &m.quantity, &m.values)?;
                continue;
            }
            let label = format!("{}[{}]", m.quantity, m.harvester);
            let Some(output) = ss
                .outputs
                .iter()
                .position(|o| o.quantity == m.quantity && o.harvester == Some(m.harvester))
            else {
                warnings.push(format!(
                    "segment {s}: channel `{label}` is not a model output; left out of the fit"
                ));
                continue;
            };
            check_values(s, d, &ss.outputs[output].name, &m.values)?;
            let index = match channels.iter().position(|c| c.output == output) {
                Some(i) => i,
                None => {
                    channels.push(Channel {
                        name: ss.outputs[output].name.clone(),
                        quantity: m.quantity.clone(),
                        harvester: m.harvester,
                        output,
                    });
                    channels.len() - 1
                }
            };
            used.push((index, m.values.clone()));
        }
        if used.is_empty() {
            let given: Vec<String> = d
                .outputs
                .iter()
                .map(|m| format!("{}[{}]", m.quantity, m.harvester))
                .collect();
            let mut predicted: Vec<&str> = ss.outputs.iter().map(|o| o.quantity).collect();
            predicted.dedup();
            return Err(IdentifyError::MissingOutputs {
                segment: s,
                given: if given.is_empty() {
                    "none".into()
                } else {
                    given.join(", ")
                },
                predicted: predicted.join(", "),
            });
        }
        prepared.push(Prepared {
            source: d.clone(),
            channels: used,
        });
    }
    Ok((channels, prepared, warnings))
}

fn check_segment(s: usize, d: &Dataset, lowest_hz: f64) -> Result<(), IdentifyError> {
    if !(d.rate_hz > 0.0 && d.rate_hz.is_finite()) {
        return Err(IdentifyError::BadRate {
            segment: s,
            rate_hz: d.rate_hz,
        });
    }
    if d.input.is_empty() {
        return Err(IdentifyError::MissingInput { segment: s });
    }
    check_values(s, d, "input", &d.input)?;
    let duration_s = (d.input.len() - 1) as f64 / d.rate_hz;
    let needed_s = PERIODS / lowest_hz;
    if lowest_hz > 0.0 && duration_s < needed_s {
        return Err(IdentifyError::TooShort {
            segment: s,
            duration_s,
            needed_s,
            periods: PERIODS,
            lowest_hz,
        });
    }
    Ok(())
}

fn check_values(s: usize, d: &Dataset, name: &str, v: &[f64]) -> Result<(), IdentifyError> {
    if v.len() != d.input.len() {
        return Err(IdentifyError::LengthMismatch {
            segment: s,
            channel: name.into(),
            len: v.len(),
            input_len: d.input.len(),
        });
    }
    let bad: Vec<usize> = (0..v.len()).filter(|&k| !v[k].is_finite()).collect();
    if let (Some(&first), Some(&last)) = (bad.first(), bad.last()) {
        return Err(IdentifyError::NonFinite {
            segment: s,
            channel: name.into(),
            count: bad.len(),
            from_s: d.time_s(first),
            to_s: d.time_s(last),
        });
    }
    let max = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let min = v.iter().copied().fold(f64::INFINITY, f64::min);
    if max == min {
        return Err(IdentifyError::Flat {
            segment: s,
            channel: name.into(),
            value: max,
        });
    }
    for level in [max, min] {
        if let Some((count, first, last)) = clipped_runs(v, level) {
            return Err(IdentifyError::Clipped {
                segment: s,
                channel: name.into(),
                level,
                count,
                from_s: d.time_s(first),
                to_s: d.time_s(last),
            });
        }
    }
    Ok(())
}

/// Samples in runs of >= 5 at exactly `level`, if they are >= 0.2 % of
/// the record: (count, first index, last index).
fn clipped_runs(v: &[f64], level: f64) -> Option<(usize, usize, usize)> {
    let (mut count, mut first, mut last, mut run) = (0, usize::MAX, 0, 0);
    for k in 0..=v.len() {
        if k < v.len() && v[k] == level {
            run += 1;
            continue;
        }
        if run >= 5 {
            count += run;
            first = first.min(k - run);
            last = k - 1;
        }
        run = 0;
    }
    (count > 0 && count as f64 >= 0.002 * v.len() as f64).then_some((count, first, last))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clipping_needs_runs_at_the_extreme() {
        let sine: Vec<f64> = (0..2000).map(|k| (k as f64 * 0.05).sin()).collect();
        assert_eq!(clipped_runs(&sine, 1.0), None);
        let clipped: Vec<f64> = sine.iter().map(|v| v.min(0.9)).collect();
        let (count, first, _) = clipped_runs(&clipped, 0.9).unwrap();
        assert!(count > 100, "{count}");
        assert!(clipped[first] == 0.9 && (first == 0 || clipped[first - 1] < 0.9));
    }
}
