//! Which recorded channels feed a fit, and how recorded columns become
//! [`Dataset`] segments: the group holding the base motion (a
//! `base_displacement` channel, else `base_acceleration`), every channel
//! of that group the model predicts as an output, and the split of a
//! time series at its gaps (a step over 1.5 times the median step; gaps
//! are never bridged). Without base motion (a road test), a corner's
//! wheel motion (`bottom_acceleration`, else `bottom_displacement`) drives
//! that corner's suspension stage (`stage`), with the channels of its
//! harvester as outputs. Shared by the offline `identify` command and the
//! live sliding-window refit. Owns the mapping; it must not fit or read
//! files.

use super::stage::{self, STAGE_OUTPUTS, WHEEL_INPUTS};
use super::{BaseInput, Dataset, Identification, IdentifyError, MeasuredChannel, Options};
use crate::model::StateSpace;
use crate::recording::ChannelGroup;
use crate::rig::Rig;
use std::collections::BTreeMap;

/// Quantities the model predicts, usable as fit outputs.
pub const OUTPUT_QUANTITIES: &[&str] = &[
    "voltage",
    "current",
    "force",
    "relative_displacement",
    "relative_velocity",
    "top_displacement",
    "top_acceleration",
    "bottom_displacement",
    "bottom_acceleration",
    "base_force",
];

/// One recorded channel used as a fit output.
#[derive(Clone, Debug, PartialEq)]
pub struct FitOutput {
    /// Column in its group.
    pub column: usize,
    pub quantity: String,
    /// The rig channel's harvester (0 for a quarter car).
    pub harvester: usize,
    /// The recorded channel's name.
    pub name: String,
}

/// The channels of one group that a fit uses.
#[derive(Clone, Debug, PartialEq)]
pub struct FitChannels {
    pub group: usize,
    /// Column of the base motion.
    pub input: usize,
    pub input_kind: BaseInput,
    pub outputs: Vec<FitOutput>,
    /// Without base motion: the corner (harvester) whose suspension stage
    /// the wheel motion in `input` drives.
    pub stage: Option<usize>,
    /// The recorded input channel's name and quantity.
    pub input_name: String,
    pub input_quantity: String,
}

impl FitChannels {
    /// Find the base motion input and the outputs among `groups`, naming
    /// what is missing. A caller that fits road tests too uses
    /// [`FitChannels::find_input`] and [`FitChannels::options`].
    pub fn find(rig: &Rig, groups: &[ChannelGroup]) -> Result<FitChannels, IdentifyError> {
        FitChannels::find_base(rig, groups)
    }

    /// As [`FitChannels::find`], else the first corner's wheel motion (a
    /// road test): that plan's `stage` must reach the fit's options
    /// ([`FitChannels::options`]), or the wheel would be taken for the base.
    pub fn find_input(rig: &Rig, groups: &[ChannelGroup]) -> Result<FitChannels, IdentifyError> {
        match FitChannels::find_base(rig, groups) {
            Err(IdentifyError::NoBaseMotion) => FitChannels::find_corners(rig, groups)?
                .into_iter()
                .next()
                .ok_or(IdentifyError::NoBaseMotion),
            other => other,
        }
    }

    /// One plan per corner with wheel motion, in harvester order (none
    /// when the recording has base motion: the whole rig is fitted then).
    pub fn find_corners(
        rig: &Rig,
        groups: &[ChannelGroup],
    ) -> Result<Vec<FitChannels>, IdentifyError> {
        if FitChannels::find_base(rig, groups).is_ok() {
            return Ok(Vec::new());
        }
        let mut out = Vec::new();
        for h in 0..stage::corners(rig) {
            if let Some(plan) = FitChannels::find_stage(rig, groups, h)? {
                out.push(plan);
            }
        }
        Ok(out)
    }

    /// The plan of corner `h`'s stage: its wheel motion in, the channels
    /// of its harvester and clock the stage predicts out.
    fn find_stage(
        rig: &Rig,
        groups: &[ChannelGroup],
        h: usize,
    ) -> Result<Option<FitChannels>, IdentifyError> {
        let on_corner = |name: &str| rig.harvester_of(name) == h;
        let found = WHEEL_INPUTS.iter().find_map(|(q, kind)| {
            groups.iter().enumerate().find_map(|(g, grp)| {
                grp.channels
                    .iter()
                    .position(|c| c.quantity == *q && on_corner(&c.name))
                    .map(|c| (g, c, *kind))
            })
        });
        let Some((group, input, input_kind)) = found else {
            return Ok(None);
        };
        let grp = &groups[group];
        let outputs: Vec<FitOutput> = grp
            .channels
            .iter()
            .enumerate()
            .filter(|(_, c)| STAGE_OUTPUTS.contains(&c.quantity.as_str()) && on_corner(&c.name))
            .map(|(column, c)| FitOutput {
                column,
                quantity: c.quantity.clone(),
                harvester: h,
                name: c.name.clone(),
            })
            .collect();
        if outputs.is_empty() {
            return Err(IdentifyError::NoOutputChannel {
                group: grp.name.clone(),
                quantities: STAGE_OUTPUTS.join(", "),
            });
        }
        Ok(Some(FitChannels {
            group,
            input,
            input_kind,
            outputs,
            stage: Some(h),
            input_name: grp.channels[input].name.clone(),
            input_quantity: grp.channels[input].quantity.clone(),
        }))
    }

    /// `options` for this plan: the stage's corner, and for a stage the
    /// stage's default keys unless `keys_given` (`--fit`).
    pub fn options(&self, rig: &Rig, options: &Options, keys_given: bool) -> Options {
        let mut out = options.clone();
        out.stage = self.stage;
        if let (Some(h), false) = (self.stage, keys_given) {
            out.keys = stage::default_keys(rig, h);
        }
        out
    }

    /// Which input the fit uses and what it fits, for the user.
    pub fn describe(&self) -> String {
        match self.stage {
            None => format!(
                "input: {} `{}`: the whole rig, driven by the base motion",
                self.input_quantity, self.input_name
            ),
            Some(h) => format!(
                "input: {} `{}` (corner {h}): no base motion recorded, so the suspension \
                 stage of corner {h} is fitted, driven by its wheel motion",
                self.input_quantity, self.input_name
            ),
        }
    }

    fn find_base(rig: &Rig, groups: &[ChannelGroup]) -> Result<FitChannels, IdentifyError> {
        let find = |q: &str| {
            groups.iter().enumerate().find_map(|(g, grp)| {
                grp.channels
                    .iter()
                    .position(|c| c.quantity == q)
                    .map(|c| (g, c))
            })
        };
        let ((group, input), input_kind) =
            match (find("base_displacement"), find("base_acceleration")) {
                (Some(i), _) => (i, BaseInput::Displacement),
                (None, Some(i)) => (i, BaseInput::Acceleration),
                (None, None) => return Err(IdentifyError::NoBaseMotion),
            };
        let grp = &groups[group];
        let outputs: Vec<FitOutput> = grp
            .channels
            .iter()
            .enumerate()
            .filter(|(_, c)| OUTPUT_QUANTITIES.contains(&c.quantity.as_str()))
            .map(|(column, c)| FitOutput {
                column,
                quantity: c.quantity.clone(),
                harvester: rig.harvester_of(&c.name),
                name: c.name.clone(),
            })
            .collect();
        if outputs.is_empty() {
            return Err(IdentifyError::NoOutputChannel {
                group: grp.name.clone(),
                quantities: OUTPUT_QUANTITIES.join(", "),
            });
        }
        Ok(FitChannels {
            group,
            input,
            input_kind,
            outputs,
            stage: None,
            input_name: grp.channels[input].name.clone(),
            input_quantity: grp.channels[input].quantity.clone(),
        })
    }

    /// The columns a fit reads, input first, then the outputs in order.
    pub fn columns(&self) -> Vec<usize> {
        std::iter::once(self.input)
            .chain(self.outputs.iter().map(|o| o.column))
            .collect()
    }

    /// Key a result's per-channel figures (NRMSE, noise) by the recorded
    /// channel names; the fit names them by model output.
    pub fn name_results(&self, ss: &StateSpace, r: &mut Identification) {
        let rename = |map: &mut BTreeMap<String, f64>| {
            for o in &self.outputs {
                let model_name = ss
                    .outputs
                    .iter()
                    .find(|m| m.measures(&o.quantity, o.harvester))
                    .map(|m| m.name.clone());
                if let Some(m) = model_name
                    && let Some(v) = map.remove(&m)
                {
                    map.insert(o.name.clone(), v);
                }
            }
        };
        rename(&mut r.fit.nrmse);
        rename(&mut r.fit.noise);
    }

    /// A held-back fit's reasons with the channels named as `name_results`
    /// names them.
    pub fn name_held_back(&self, ss: &StateSpace, h: &mut super::HeldBack) {
        for r in &mut h.reasons {
            let super::HoldBack::PoorFit { channel, .. } = r else {
                continue;
            };
            let measured = self.outputs.iter().find(|o| {
                ss.outputs
                    .iter()
                    .any(|m| m.name == *channel && m.measures(&o.quantity, o.harvester))
            });
            if let Some(o) = measured {
                *channel = o.name.clone();
            }
        }
    }

    /// Segments of the samples with times in `lo..hi`, split at gaps.
    /// `columns[j]` is the series of `self.columns()[j]`, as long as `t`.
    pub fn segments(&self, t: &[i64], columns: &[Vec<f64>], lo: i64, hi: i64) -> Vec<Dataset> {
        if t.len() < 2 {
            return Vec::new();
        }
        let mut steps: Vec<i64> = t.windows(2).map(|w| w[1] - w[0]).collect();
        steps.sort_unstable();
        let median = steps[steps.len() / 2].max(1);
        let rate_hz = 1e9 / median as f64;
        let mut out = Vec::new();
        let mut start = None;
        for k in 0..=t.len() {
            let inside = k < t.len() && (lo..hi).contains(&t[k]);
            let gap = k > 0 && k < t.len() && (t[k] - t[k - 1]) as f64 > 1.5 * median as f64;
            if let Some(s) = start
                && (!inside || gap)
            {
                out.push(self.dataset(t, columns, s, k, rate_hz));
                start = None;
            }
            if inside && start.is_none() {
                start = Some(k);
            }
        }
        out
    }

    fn dataset(&self, t: &[i64], columns: &[Vec<f64>], a: usize, b: usize, rate: f64) -> Dataset {
        Dataset {
            rate_hz: rate,
            t0_ns: t[a],
            input: columns[0][a..b].to_vec(),
            input_kind: self.input_kind,
            outputs: self
                .outputs
                .iter()
                .zip(&columns[1..])
                .map(|(o, values)| MeasuredChannel {
                    quantity: o.quantity.clone(),
                    harvester: o.harvester,
                    values: values[a..b].to_vec(),
                })
                .collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::recording::ChannelInfo;

    fn plan() -> FitChannels {
        let rig = crate::rig::Rig::parse(
            include_str!("../../rigs/thesis-2dof-halbach.toml"),
            "halbach",
            &[],
        )
        .expect("rig");
        let groups = vec![ChannelGroup {
            name: "daq".into(),
            channels: vec![
                ChannelInfo::new("temp", "temperature", "C"),
                ChannelInfo::new("zb", "base_displacement", "m"),
                ChannelInfo::new("u", "voltage", "V"),
            ],
        }];
        FitChannels::find(&rig, &groups).expect("plan")
    }

    #[test]
    fn finds_the_input_and_the_predicted_outputs_only() {
        let p = plan();
        assert_eq!((p.group, p.input), (0, 1));
        assert_eq!(p.columns(), vec![1, 2]);
        assert_eq!(p.outputs[0].name, "u");
    }

    #[test]
    fn splits_at_gaps_and_honours_the_range() {
        let p = plan();
        // 10 samples at 1 ms, a 5 ms gap, then 10 more.
        let t: Vec<i64> = (0..10)
            .map(|k| k * 1_000_000)
            .chain((0..10).map(|k| 14_000_000 + k * 1_000_000))
            .collect();
        let cols = vec![(0..20).map(f64::from).collect::<Vec<_>>(), vec![0.5; 20]];
        let s = p.segments(&t, &cols, i64::MIN, i64::MAX);
        assert_eq!(s.len(), 2);
        assert_eq!((s[0].samples(), s[1].samples()), (10, 10));
        assert_eq!(s[1].t0_ns, 14_000_000);
        assert_eq!(s[1].input[0], 10.0);
        assert!((s[0].rate_hz - 1000.0).abs() < 1e-9);
        let s = p.segments(&t, &cols, 2_000_000, 16_000_000);
        assert_eq!(
            s.iter().map(|d| d.samples()).collect::<Vec<_>>(),
            vec![8, 2]
        );
    }

    #[test]
    fn without_base_motion_each_corner_wheel_drives_its_stage() {
        let text = include_str!("../../rigs/half-car-road.toml");
        let rig = crate::rig::Rig::parse(text, "half-car-road", &[]).expect("rig");
        let names = [
            ("a_wheel_front", "bottom_acceleration"),
            ("a_body_front", "top_acceleration"),
            ("v_load_front", "voltage"),
            ("a_wheel_rear", "bottom_acceleration"),
            ("travel_rear", "relative_displacement"),
        ];
        let groups = vec![ChannelGroup {
            name: "car".into(),
            channels: names
                .iter()
                .map(|(n, q)| ChannelInfo::new(n, q, "-"))
                .collect(),
        }];
        // The base-only plan refuses: a caller that ignored `stage` would
        // take the wheel for the base.
        assert_eq!(
            FitChannels::find(&rig, &groups),
            Err(IdentifyError::NoBaseMotion)
        );
        let corners = FitChannels::find_corners(&rig, &groups).unwrap();
        assert_eq!(corners.len(), 2);
        let rear = &corners[1];
        assert_eq!(
            (rear.stage, rear.input, rear.input_kind),
            (Some(1), 3, BaseInput::Acceleration)
        );
        let outs: Vec<&str> = rear.outputs.iter().map(|o| o.name.as_str()).collect();
        assert_eq!(outs, ["travel_rear"]);
        assert_eq!(FitChannels::find_input(&rig, &groups).unwrap(), corners[0]);
        let opts = rear.options(&rig, &Options::default(), false);
        assert_eq!(opts.stage, Some(1));
        assert_eq!(
            opts.keys,
            [
                "harvester.bl_tm",
                "model.rear.c2_ns_per_m",
                "model.rear.k2_n_per_m"
            ]
        );
        assert!(corners[0].describe().contains("`a_wheel_front` (corner 0)"));
    }
}
