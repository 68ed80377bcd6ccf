//! The simulated rig as a source: the model of a rig file driven by an
//! excitation, with the rig's sensor noise and quantisation, producing the
//! channels a real rig of that file would (or, when the file declares no
//! channels, every model output).

use super::{Feed, Source, SourceReport, SourceRun};
use crate::acquire::Overflow;
use crate::model::StateSpace;
use crate::recording::{ChannelGroup, ChannelInfo, SampleBlock};
use crate::rig::{Channel, Pacing};
use crate::simulation::{self, Column, ColumnKind, Run};
use rand::{RngExt, SeedableRng};

/// One recorded channel of the simulated source.
#[derive(Clone, Debug)]
pub struct SimChannel {
    pub info: ChannelInfo,
    /// Which model column feeds it (None: a quantity the model does not
    /// know, recorded as NaN).
    pub column: Option<Column>,
    pub noise_rms: f64,
    pub resolution: f64,
    /// A value the run holds constant instead of a model column: the
    /// excitation's speed for a `vehicle_speed` channel on a road run.
    pub constant: Option<f64>,
}

/// Map a rig's channels onto model columns; with no channels, every column.
pub fn sim_channels(ss: &StateSpace, channels: &[Channel]) -> Vec<SimChannel> {
    let cols = simulation::columns(ss);
    if channels.is_empty() {
        return cols
            .into_iter()
            .map(|c| {
                let quantity = match c.kind {
                    ColumnKind::Output(i) => ss.outputs[i].quantity.to_string(),
                    ColumnKind::Power(_) | ColumnKind::TotalPower => "power".to_string(),
                };
                SimChannel {
                    info: ChannelInfo::new(&c.name, &quantity, c.unit),
                    column: Some(c),
                    noise_rms: 0.0,
                    resolution: 0.0,
                    constant: None,
                }
            })
            .collect();
    }
    channels
        .iter()
        .map(|ch| {
            let column = cols.iter().find(|c| matches_channel(ss, c, ch)).cloned();
            let mut info = ChannelInfo::new(&ch.name, &ch.quantity, &ch.unit);
            info.scale = ch.scale;
            info.offset = ch.offset;
            info.description = ch.description.clone();
            SimChannel {
                info,
                column,
                noise_rms: ch.noise_rms,
                resolution: ch.resolution,
                constant: None,
            }
        })
        .collect()
}

fn matches_channel(ss: &StateSpace, c: &Column, ch: &Channel) -> bool {
    match c.kind {
        ColumnKind::Output(i) => ss.outputs[i].measures(&ch.quantity, ch.harvester),
        ColumnKind::Power(h) => ch.quantity == "power" && h == ch.harvester,
        ColumnKind::TotalPower => false,
    }
}

/// A road run's `vehicle_speed` channels hold the excitation's speed, in
/// the channel's unit (m/s, km/h, kph or mph; another unit stays NaN, and
/// the road analysis names it). Other runs do not travel: NaN, as for any
/// quantity the model does not know.
pub fn set_vehicle_speed(channels: &mut [SimChannel], run: &Run) {
    let Some(speed_kmh) = run.excitation.speed_kmh() else {
        return;
    };
    for c in channels
        .iter_mut()
        .filter(|c| c.info.quantity == "vehicle_speed")
    {
        if let Ok(to_m_per_s) = crate::analysis::road::speed_to_m_per_s(&c.info.name, &c.info.unit)
        {
            c.constant = Some(speed_kmh / 3.6 / to_m_per_s);
        }
    }
}

/// The simulated rig source.
pub struct SimSource {
    pub name: String,
    pub ss: StateSpace,
    pub run: Run,
    pub channels: Vec<SimChannel>,
    pub pacing: Pacing,
    pub seed: u64,
    /// Timestamp of sample 0, ns (the wall clock at start for live runs,
    /// 0 for offline simulation).
    pub start_ns: i64,
    /// Rows per block.
    pub block_rows: usize,
    /// Simulate this many times faster than the recorded rate and keep
    /// every n-th sample: recorded samples of a smooth response, not of
    /// one interpolated between them (1: record every simulated sample).
    pub oversample: usize,
}

impl SimSource {
    /// The simulated `rig` (its state space `ss`) running `run`, with the
    /// rig's channels (or every model output when it declares none) and
    /// the seed of its `sim` source; blocks of 50 ms.
    pub fn for_rig(
        rig: &crate::rig::Rig,
        ss: StateSpace,
        run: Run,
        pacing: Pacing,
        start_ns: i64,
    ) -> SimSource {
        let mut channels = sim_channels(&ss, &rig.channels);
        set_vehicle_speed(&mut channels, &run);
        let block_rows = ((run.rate_hz / 20.0).round() as usize).clamp(1, 4096);
        let seed = rig
            .sources
            .iter()
            .find_map(|s| match s.kind {
                crate::rig::SourceKind::Sim { seed, .. } => Some(seed),
                _ => None,
            })
            .unwrap_or(0);
        SimSource {
            name: "sim".into(),
            ss,
            run,
            channels,
            pacing,
            seed,
            start_ns,
            block_rows,
            oversample: 1,
        }
    }
}

impl Source for SimSource {
    fn name(&self) -> String {
        self.name.clone()
    }

    fn groups(&self) -> Vec<ChannelGroup> {
        vec![ChannelGroup {
            name: self.name.clone(),
            channels: self.channels.iter().map(|c| c.info.clone()).collect(),
        }]
    }

    fn overflow(&self) -> Overflow {
        match self.pacing {
            // A simulated rig at real time stands in for hardware: it cannot
            // wait either.
            Pacing::Realtime => Overflow::DropAndCount,
            Pacing::Max => Overflow::Wait,
        }
    }

    fn run(self: Box<Self>, mut feed: Feed) -> SourceRun {
        Box::pin(async move {
            let this = *self;
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(this.seed);
            let cols: Vec<Column> = simulation::columns(&this.ss);
            let mut stepper = this.run.stepper(&this.ss);
            let dt_ns = 1e9 / this.run.rate_hz;
            if this.pacing == Pacing::Realtime {
                feed.pace(1.0).origin(0);
            }
            let index: Vec<Option<usize>> = this
                .channels
                .iter()
                .map(|c| {
                    c.column
                        .as_ref()
                        .and_then(|col| cols.iter().position(|k| k == col))
                })
                .collect();
            let mut values = Vec::new();
            let mut row = vec![0.0; this.channels.len()];
            let os = this.oversample.max(1);
            let step = this.block_rows.max(1).div_ceil(os) * os;
            while let Some((first, y)) = stepper.next_block(step) {
                if feed.is_stopped() {
                    break;
                }
                let mut block = SampleBlock::new(feed.group_base, (first / os) as u64, now_ns());
                for k in (0..y.ncols()).filter(|k| (first + k) % os == 0) {
                    simulation::column_values(&this.ss, &cols, y.column(k).as_slice(), &mut values);
                    for ((r, c), i) in row.iter_mut().zip(&this.channels).zip(&index) {
                        *r = measure(c, *i, &values, &mut rng);
                    }
                    let t = this.start_ns + ((first + k) as f64 * dt_ns).round() as i64;
                    block.push_row(t, &row);
                }
                // Due when its last sample is: the source time of its end.
                let end_ns = ((first + y.ncols()) as f64 * dt_ns).round() as i64;
                if !feed.due(end_ns).await {
                    break;
                }
                block.t_host_ns = now_ns();
                if !feed.block(block, None).await {
                    break;
                }
            }
            // Rows, blocks and drops come from the output (the runner).
            Ok(SourceReport::named(this.name))
        })
    }
}

/// A channel's reading: the model value with sensor noise, quantised.
fn measure(c: &SimChannel, index: Option<usize>, values: &[f64], rng: &mut impl RngExt) -> f64 {
    let mut v = match (c.constant, index) {
        (Some(v), _) => v,
        (None, Some(i)) => values[i],
        (None, None) => return f64::NAN,
    };
    if c.noise_rms > 0.0 {
        v += c.noise_rms * gaussian(rng);
    }
    if c.resolution > 0.0 {
        v = (v / c.resolution).round() * c.resolution;
    }
    v
}

/// Standard normal by Box-Muller.
fn gaussian(rng: &mut impl RngExt) -> f64 {
    let u1: f64 = rng.random_range(f64::MIN_POSITIVE..1.0);
    let u2: f64 = rng.random_range(0.0..1.0);
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

/// Wall clock, ns since the Unix epoch.
pub fn now_ns() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as i64)
        .unwrap_or(0)
}
