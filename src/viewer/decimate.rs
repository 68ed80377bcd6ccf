//! Min/max envelope decimation for the live view, and the rule that picks
//! the bucket size. Pure: slices in, vectors out.
//!
//! A plain "every n-th sample" decimation hides exactly what one watches a
//! shaker trace for (peaks, clipping, spikes), so each bucket of `bucket`
//! samples is replaced by its minimum and its maximum, in the order they
//! occurred. The envelope a plot draws from that is the envelope of the
//! full-rate signal.

/// Decimate `(t, v)` to the min and the max of every `bucket` consecutive
/// samples, in time order. A bucket whose min and max are the same sample
/// (e.g. `bucket` 1, or a constant run) emits it once. NaN values are
/// ignored when looking for the extremes; a bucket of only NaNs emits its
/// first sample so that the gap stays visible. `bucket` 0 is taken as 1.
/// `t` and `v` must have the same length (the shorter one bounds the
/// result).
pub fn decimate_min_max(t: &[i64], v: &[f64], bucket: usize) -> (Vec<i64>, Vec<f64>) {
    let n = t.len().min(v.len());
    let bucket = bucket.max(1);
    if bucket == 1 {
        return (t[..n].to_vec(), v[..n].to_vec());
    }
    let cap = 2 * n.div_ceil(bucket);
    let (mut t_out, mut v_out) = (Vec::with_capacity(cap), Vec::with_capacity(cap));
    let mut start = 0;
    while start < n {
        let end = (start + bucket).min(n);
        match extremes(&v[start..end]) {
            Some((lo, hi)) => {
                let (first, second) = if lo <= hi { (lo, hi) } else { (hi, lo) };
                t_out.push(t[start + first]);
                v_out.push(v[start + first]);
                if second != first {
                    t_out.push(t[start + second]);
                    v_out.push(v[start + second]);
                }
            }
            None => {
                t_out.push(t[start]);
                v_out.push(v[start]);
            }
        }
        start = end;
    }
    (t_out, v_out)
}

/// [`decimate_min_max`] of a series that arrives in pieces: only whole
/// buckets go out, the rest waits for the next piece (or
/// [`finish`](Self::finish)), so the envelope does not depend on how the
/// series was cut. (Decimating each 10-row piece of a real-time source on
/// its own gave two points per piece whatever the bucket.)
#[derive(Clone, Debug, Default)]
pub struct StreamingEnvelope {
    bucket: usize,
    t: Vec<i64>,
    v: Vec<f64>,
}

impl StreamingEnvelope {
    pub fn new(bucket: usize) -> Self {
        StreamingEnvelope {
            bucket: bucket.max(1),
            ..Self::default()
        }
    }

    /// The bucket size, for series whose rate is only known later.
    pub fn set_bucket(&mut self, bucket: usize) {
        self.bucket = bucket.max(1);
    }

    /// Take a piece; the envelope of the whole buckets so far.
    pub fn push(&mut self, t: &[i64], v: &[f64]) -> (Vec<i64>, Vec<f64>) {
        let n = t.len().min(v.len());
        if self.bucket == 1 && self.t.is_empty() {
            return (t[..n].to_vec(), v[..n].to_vec());
        }
        self.t.extend_from_slice(&t[..n]);
        self.v.extend_from_slice(&v[..n]);
        let whole = self.t.len() / self.bucket * self.bucket;
        let out = decimate_min_max(&self.t[..whole], &self.v[..whole], self.bucket);
        self.t.drain(..whole);
        self.v.drain(..whole);
        out
    }

    /// The envelope of what is left (a last, partial bucket).
    pub fn finish(&mut self) -> (Vec<i64>, Vec<f64>) {
        let out = decimate_min_max(&self.t, &self.v, self.bucket);
        self.t.clear();
        self.v.clear();
        out
    }
}

/// Indices of the (first) minimum and (first) maximum, ignoring NaN.
fn extremes(v: &[f64]) -> Option<(usize, usize)> {
    let mut best: Option<(usize, usize)> = None;
    for (k, &x) in v.iter().enumerate() {
        if x.is_nan() {
            continue;
        }
        best = Some(match best {
            None => (k, k),
            Some((lo, hi)) => (
                if x < v[lo] { k } else { lo },
                if x > v[hi] { k } else { hi },
            ),
        });
    }
    best
}

/// How hard to decimate: a configured ceiling on points per second per
/// channel, times a "falling behind" factor the sink raises when its link
/// to the viewer cannot keep up and lowers again when it can.
#[derive(Clone, Debug, PartialEq)]
pub struct Decimation {
    /// Points per second per channel the view should get at most (`None`:
    /// every sample, unless behind).
    pub max_points_per_s: Option<f64>,
    /// 1 when keeping up; doubled each time the sink finds itself behind,
    /// halved when it has caught up; at most [`Decimation::MAX_BEHIND`].
    pub behind_factor: usize,
}

impl Decimation {
    /// The largest factor falling behind can reach (1:1024 is still a
    /// readable envelope at 100 kHz).
    pub const MAX_BEHIND: usize = 1024;

    pub fn new(max_points_per_s: Option<f64>) -> Self {
        Decimation {
            max_points_per_s,
            behind_factor: 1,
        }
    }

    /// Bucket size for a channel sampled at `rate_hz`: each bucket yields
    /// two points, so the ceiling needs `rate / (max / 2)` samples a bucket.
    pub fn bucket(&self, rate_hz: f64) -> usize {
        let by_rate = match self.max_points_per_s {
            Some(max) if max > 0.0 && rate_hz.is_finite() && rate_hz > max => {
                (rate_hz / (max / 2.0)).ceil() as usize
            }
            _ => 1,
        };
        by_rate.max(1).saturating_mul(self.behind_factor.max(1))
    }

    /// The view fell behind: decimate twice as hard. Returns whether the
    /// factor changed.
    pub fn fell_behind(&mut self) -> bool {
        let next = (self.behind_factor * 2).min(Self::MAX_BEHIND);
        let changed = next != self.behind_factor;
        self.behind_factor = next;
        changed
    }

    /// The view caught up: decimate half as hard. Returns whether the factor
    /// changed.
    pub fn caught_up(&mut self) -> bool {
        let next = (self.behind_factor / 2).max(1);
        let changed = next != self.behind_factor;
        self.behind_factor = next;
        changed
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    /// For every bucket of the input, its min and max values are in the
    /// output, at their own timestamps, and the output is in time order.
    fn check_envelope(t: &[i64], v: &[f64], bucket: usize) {
        let (td, vd) = decimate_min_max(t, v, bucket);
        assert_eq!(td.len(), vd.len());
        assert!(td.windows(2).all(|w| w[0] < w[1]), "time order: {td:?}");
        assert!(td.len() <= 2 * t.len().div_ceil(bucket.max(1)));
        for (chunk_t, chunk_v) in t.chunks(bucket.max(1)).zip(v.chunks(bucket.max(1))) {
            let lo = chunk_v.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = chunk_v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            for want in [lo, hi] {
                let k = chunk_v.iter().position(|&x| x == want).unwrap();
                let at = td.iter().position(|&x| x == chunk_t[k]);
                assert_eq!(at.map(|i| vd[i]), Some(want), "bucket at t={}", chunk_t[0]);
            }
        }
    }

    #[test]
    fn keeps_min_and_max_of_every_bucket() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for bucket in [1, 2, 3, 7, 64, 1000] {
            let n = 997;
            let t: Vec<i64> = (0..n).map(|k| 1_000 + 500 * k as i64).collect();
            let v: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
            check_envelope(&t, &v, bucket);
        }
    }

    #[test]
    fn a_single_spike_survives_heavy_decimation() {
        let t: Vec<i64> = (0..10_000).collect();
        let mut v = vec![0.0; 10_000];
        v[4321] = 9.5;
        let (td, vd) = decimate_min_max(&t, &v, 1000);
        assert!(vd.len() <= 20);
        let k = vd.iter().position(|&x| x == 9.5).expect("spike kept");
        assert_eq!(td[k], 4321);
    }

    #[test]
    fn max_before_min_keeps_time_order() {
        let (t, v) = decimate_min_max(&[0, 1, 2, 3], &[0.0, 5.0, -5.0, 0.0], 4);
        assert_eq!(t, vec![1, 2]);
        assert_eq!(v, vec![5.0, -5.0]);
    }

    #[test]
    fn nan_is_skipped_and_all_nan_bucket_kept_once() {
        let (t, v) = decimate_min_max(
            &[0, 1, 2, 3, 4, 5],
            &[f64::NAN, 1.0, 2.0, f64::NAN, f64::NAN, f64::NAN],
            3,
        );
        assert_eq!(t, vec![1, 2, 3]);
        assert_eq!(&v[..2], &[1.0, 2.0]);
        assert!(v[2].is_nan());
    }

    #[test]
    fn a_series_in_pieces_is_thinned_as_the_whole() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let n = 1003;
        let t: Vec<i64> = (0..n).map(|k| k as i64).collect();
        let v: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
        for (bucket, piece) in [(10, 10), (50, 10), (50, 7), (3, 100), (1, 10)] {
            let mut s = StreamingEnvelope::new(bucket);
            let (mut td, mut vd) = (Vec::new(), Vec::new());
            for (pt, pv) in t.chunks(piece).zip(v.chunks(piece)) {
                let (a, b) = s.push(pt, pv);
                td.extend(a);
                vd.extend(b);
            }
            let (a, b) = s.finish();
            td.extend(a);
            vd.extend(b);
            assert_eq!(
                (td, vd),
                decimate_min_max(&t, &v, bucket),
                "{bucket}/{piece}"
            );
        }
    }

    #[test]
    fn bucket_one_is_identity() {
        let t = [5, 6, 7];
        let v = [1.0, 1.0, -2.0];
        assert_eq!(decimate_min_max(&t, &v, 0), (t.to_vec(), v.to_vec()));
    }

    #[test]
    fn bucket_from_rate_ceiling_and_behind_factor() {
        let mut d = Decimation::new(Some(1000.0));
        assert_eq!(d.bucket(500.0), 1);
        assert_eq!(d.bucket(10_000.0), 20);
        assert!(d.fell_behind());
        assert_eq!(d.bucket(10_000.0), 40);
        assert!(d.caught_up());
        assert!(!d.caught_up());
        assert_eq!(d.bucket(10_000.0), 20);
        let mut off = Decimation::new(None);
        assert_eq!(off.bucket(1e6), 1);
        for _ in 0..20 {
            off.fell_behind();
        }
        assert_eq!(off.bucket(1e6), Decimation::MAX_BEHIND);
    }
}
