//! What [`ViewerHandle`] draws: model overlays, FRF estimates, parameter
//! estimates and notes, sent through the view's queue (dropped and counted
//! for a viewer, waited for by a saved view). It owns the handle's
//! methods; the handle's fields and the queue are the sink's.

use super::*;

impl ViewerHandle {
    /// Overlay a model's prediction of measured channel `channel` (its
    /// leaf name, as under `signals/`): `model/<channel>` and the residual
    /// `measured - model` as `residual/<channel>`, in the trace's panel.
    pub fn log_overlay(
        &self,
        channel: &str,
        t_ns: &[i64],
        model: &[f64],
        measured: &[f64],
    ) -> Result<(), ViewerError> {
        if self.layout.signal(channel).is_none() {
            let known: Vec<_> = self
                .layout
                .signals
                .iter()
                .flatten()
                .map(|t| t.leaf.as_str())
                .collect();
            return Err(ViewerError::UnknownChannel {
                channel: channel.to_string(),
                known: known.join(", "),
            });
        }
        if model.len() != t_ns.len() || measured.len() != t_ns.len() {
            return Err(ViewerError::OverlayShape {
                channel: channel.to_string(),
                times: t_ns.len(),
                model: model.len(),
                measured: measured.len(),
            });
        }
        let residual: Vec<f64> = measured.iter().zip(model).map(|(y, m)| y - m).collect();
        let rate = rate_of(t_ns);
        let model_bucket = self.computed.bucket(MODEL_SHARE, rate);
        self.send_thinned(layout::model_path(channel), model_bucket, t_ns, model);
        let residual_bucket = self.computed.bucket(RESIDUAL_SHARE, rate);
        self.send_thinned(
            layout::residual_path(channel),
            residual_bucket,
            t_ns,
            &residual,
        );
        Ok(())
    }

    /// Send `(t_ns, values)` thinned to buckets of `bucket` across calls
    /// (an overlay arrives 10 rows at a time from a real-time source).
    fn send_thinned(&self, path: rerun::EntityPath, bucket: usize, t_ns: &[i64], values: &[f64]) {
        let (t, v) = if self.computed.0.is_none() || bucket <= 1 {
            (t_ns.to_vec(), values.to_vec())
        } else {
            let mut envelopes = self.envelopes.lock().unwrap_or_else(|e| e.into_inner());
            let e = envelopes
                .entry(path.clone())
                .or_insert_with(|| StreamingEnvelope::new(bucket));
            e.set_bucket(bucket);
            e.push(t_ns, values)
        };
        if !t.is_empty() {
            self.send(path, t, v);
        }
    }

    /// Send the last, partial buckets of the thinned overlays.
    pub(super) fn finish_thinned(&self) {
        let rest: Vec<_> = {
            let mut envelopes = self.envelopes.lock().unwrap_or_else(|e| e.into_inner());
            envelopes
                .iter_mut()
                .map(|(path, e)| (path.clone(), e.finish()))
                .collect()
        };
        for (path, (t, v)) in rest {
            if !t.is_empty() {
                self.send(path, t, v);
            }
        }
    }

    /// An FRF estimate from the base input to `channel` at source time
    /// `t_ns`, drawn at `frf/<channel>` (see [`frfplot::frf_drawing`]):
    /// magnitude (dB) and phase where the estimate can be trusted, the
    /// model's, and the coherence.
    pub fn log_frf(&self, channel: &str, t_ns: i64, estimate: &FrfView) {
        // With the stepped-sine points so far (`steps`).
        self.log_frf_with_steps(channel, t_ns, estimate);
    }

    /// A parameter estimate with its band (e.g. a 95 % interval) at source
    /// time `t_ns`: `params/<key>/value`, `.../lo`, `.../hi`.
    pub fn log_parameter(&self, key: &str, t_ns: i64, value: f64, lo: f64, hi: f64) {
        let first = self
            .styled_params
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .insert(key.to_string());
        if first {
            let n = self.styled_params.lock().map(|s| s.len()).unwrap_or(1);
            let color = layout::readable(layout::PALETTE[(n - 1) % layout::PALETTE.len()]);
            let band = layout::model_color(color);
            for (part, name, color, width) in [
                ("value", key.to_string(), color, 2.5),
                ("lo", format!("{key} 95 % lo"), band, 1.0),
                ("hi", format!("{key} 95 % hi"), band, 1.0),
                ("start", format!("{key} start"), layout::START_COLOR, 1.0),
                ("truth", format!("{key} truth"), layout::TRUTH_COLOR, 1.5),
            ] {
                self.push(Command::Style {
                    path: layout::param_path(key, part),
                    name,
                    color,
                    width,
                });
            }
        }
        // A band that is not known (a parameter the data cannot identify)
        // is left out rather than drawn at NaN; one wider than the value
        // itself is drawn to 0 and twice the value, so that the first,
        // loose fits do not stretch the axis a hundredfold and flatten
        // every later estimate onto its floor.
        let (lo, hi) = layout::drawn_band(value, lo, hi);
        for (part, v) in [("value", value), ("lo", lo), ("hi", hi)] {
            if v.is_finite() {
                self.send(layout::param_path(key, part), vec![t_ns], vec![v]);
            }
        }
    }

    /// Reference lines of a parameter at source time `t_ns`: where the fit
    /// started (`params/<key>/start`) and, when known (the demo), the
    /// truth (`params/<key>/truth`).
    pub fn log_parameter_marks(&self, key: &str, t_ns: i64, start: f64, truth: Option<f64>) {
        if start.is_finite() {
            self.send(layout::param_path(key, "start"), vec![t_ns], vec![start]);
        }
        if let Some(v) = truth.filter(|v| v.is_finite()) {
            self.send(layout::param_path(key, "truth"), vec![t_ns], vec![v]);
        }
    }

    /// Whether this view holds every sample (a saved view).
    pub fn is_lossless(&self) -> bool {
        self.lossless
    }

    /// A line in the events log at source time `t_ns` (a warning when
    /// `warn`, else information).
    pub fn log_note(&self, t_ns: i64, warn: bool, text: String) {
        let level = if warn {
            TextLogLevel::WARN
        } else {
            TextLogLevel::INFO
        };
        if !self.push(Command::Text { t_ns, level, text }) {
            self.dropped.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// Wait (at most `timeout`) until the worker's queue is at most half
    /// full: for offline views, which must not drop what they send.
    pub fn wait_for_room(&self, timeout: Duration) {
        let start = Instant::now();
        let half = self.tx.capacity().unwrap_or(usize::MAX) / 2;
        while self.tx.len() > half && start.elapsed() < timeout {
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    /// Points dropped through this handle (and its clones) so far.
    pub fn dropped_points(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    fn send(&self, path: rerun::EntityPath, t_ns: Vec<i64>, values: Vec<f64>) {
        let n = values.len() as u64;
        if !self.push(Command::Columns { path, t_ns, values }) {
            self.dropped.fetch_add(n, Ordering::Relaxed);
        }
    }

    pub(super) fn push(&self, cmd: Command) -> bool {
        if self.lossless {
            self.tx.send(cmd).is_ok()
        } else {
            self.tx.try_send(cmd).is_ok()
        }
    }
}

/// The pipeline draws into the view through this (the overlay, the live
/// fit); each call is the handle's own method.
impl crate::pipeline::view::Canvas for ViewerHandle {
    fn log_overlay(
        &self,
        channel: &str,
        t_ns: &[i64],
        model: &[f64],
        measured: &[f64],
    ) -> Result<(), crate::pipeline::view::ViewError> {
        Ok(ViewerHandle::log_overlay(
            self, channel, t_ns, model, measured,
        )?)
    }
    fn log_frf(&self, channel: &str, t_ns: i64, estimate: &FrfView) {
        ViewerHandle::log_frf(self, channel, t_ns, estimate);
    }
    fn log_parameter(&self, key: &str, t_ns: i64, value: f64, lo: f64, hi: f64) {
        ViewerHandle::log_parameter(self, key, t_ns, value, lo, hi);
    }
    fn log_parameter_marks(&self, key: &str, t_ns: i64, start: f64, truth: Option<f64>) {
        ViewerHandle::log_parameter_marks(self, key, t_ns, start, truth);
    }
    fn is_lossless(&self) -> bool {
        ViewerHandle::is_lossless(self)
    }
    fn log_note(&self, t_ns: i64, warn: bool, text: String) {
        ViewerHandle::log_note(self, t_ns, warn, text);
    }

    // The live road panel (`sink/road.rs`).
    fn log_road_speed(&self, t_ns: i64, speed_kmh: f64) {
        ViewerHandle::log_road_speed(self, t_ns, speed_kmh);
    }
    fn log_road_class(&self, corner: &str, t_from_ns: i64, t_to_ns: i64, class_index: f64) {
        ViewerHandle::log_road_class(self, corner, t_from_ns, t_to_ns, class_index);
    }
    fn log_road_power(&self, corner: &str, t_ns: i64, power_w: f64) {
        ViewerHandle::log_road_power(self, corner, t_ns, power_w);
    }
    fn log_road_note(&self, t_ns: i64, text: String) {
        ViewerHandle::log_road_note(self, t_ns, text);
    }
    // Stepped-sine steps and damper loops (`steps`).
    fn log_frf_step(&self, channel: &str, t_ns: i64, point: &crate::pipeline::view::StepPoint) {
        ViewerHandle::log_frf_step(self, channel, t_ns, point);
    }
    fn log_loop(&self, t_ns: i64, step: &crate::pipeline::view::LoopView) {
        ViewerHandle::log_loop(self, t_ns, step);
    }
}
