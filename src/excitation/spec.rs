//! The SPEC grammar `KIND:key=value,key=value,...`: parsing with errors
//! that say what is wrong and what is accepted, and the canonical
//! `Display` (parsing it gives the same value back).
//!
//! This file owns the names users' scripts depend on: kinds, keys, road
//! classes and models. It must not synthesise signals.

use super::spectral::road_psd;
use super::{ExcitationSpec, Posters, RoadClass, RoadModel, SpecError};
use std::fmt;

/// The grammar, quoted in every error message.
pub(super) const ACCEPTED: &str = "sine:freq_hz=F,amplitude_m=A \
    | chirp:from_hz=F0,to_hz=F1,amplitude_m=A[,sweep_s=T] \
    | step:height_m=H[,at_s=T] \
    | random:from_hz=F0,to_hz=F1,rms_m=R[,seed=S][,posters=shared|independent] \
    | road:class=A..H,speed_kmh=V[,seed=S][,model=iso8608|shaping][,from_hz=F0][,to_hz=F1]\
    [,posters=shared|independent]";

/// Each kind with its keys (required and optional).
const KINDS: [(&str, &[&str]); 5] = [
    ("sine", &["freq_hz", "amplitude_m"]),
    ("chirp", &["from_hz", "to_hz", "amplitude_m", "sweep_s"]),
    ("step", &["height_m", "at_s"]),
    ("random", &["from_hz", "to_hz", "rms_m", "seed", "posters"]),
    (
        "road",
        &[
            "class",
            "speed_kmh",
            "seed",
            "model",
            "from_hz",
            "to_hz",
            "posters",
        ],
    ),
];

const CLASSES: [(&str, RoadClass); 8] = [
    ("A", RoadClass::A),
    ("B", RoadClass::B),
    ("C", RoadClass::C),
    ("D", RoadClass::D),
    ("E", RoadClass::E),
    ("F", RoadClass::F),
    ("G", RoadClass::G),
    ("H", RoadClass::H),
];

const POSTERS: [(&str, Posters); 2] = [
    ("shared", Posters::Shared),
    ("independent", Posters::Independent),
];

const MODELS: [(&str, RoadModel); 2] = [
    ("iso8608", RoadModel::Iso8608),
    ("shaping", RoadModel::Shaping),
];

/// Parse a SPEC; every error names the SPEC, the problem and the grammar.
pub(super) fn parse(spec: &str) -> Result<ExcitationSpec, SpecError> {
    parse_inner(spec).map_err(|what| {
        SpecError(format!(
            "bad excitation \"{spec}\": {what}. Accepted: {ACCEPTED}"
        ))
    })
}

fn parse_inner(spec: &str) -> Result<ExcitationSpec, String> {
    let (kind, rest) = spec.trim().split_once(':').unwrap_or((spec.trim(), ""));
    let kind = kind.trim().to_ascii_lowercase();
    let names: Vec<&str> = KINDS.iter().map(|(name, _)| *name).collect();
    let Some((kind, keys)) = KINDS.iter().find(|(name, _)| *name == kind) else {
        return Err(format!(
            "unknown kind \"{kind}\"{}",
            did_you_mean(&kind, &names)
        ));
    };
    let fields = Fields::split(kind, keys, rest)?;
    match *kind {
        "sine" => Ok(ExcitationSpec::Sine {
            freq_hz: fields.positive("freq_hz")?,
            amplitude_m: fields.positive("amplitude_m")?,
        }),
        "chirp" => {
            let (from_hz, to_hz) = fields.band()?;
            Ok(ExcitationSpec::Chirp {
                from_hz,
                to_hz,
                amplitude_m: fields.positive("amplitude_m")?,
                sweep_s: fields.optional_positive("sweep_s")?,
            })
        }
        "step" => Ok(ExcitationSpec::Step {
            height_m: fields.number("height_m")?,
            at_s: fields.optional_number("at_s")?.unwrap_or(0.0),
        }),
        "random" => {
            let (from_hz, to_hz) = fields.band()?;
            Ok(ExcitationSpec::Random {
                from_hz,
                to_hz,
                rms_m: fields.positive("rms_m")?,
                seed: fields.seed()?,
                posters: fields.posters()?,
            })
        }
        _ => parse_road(&fields),
    }
}

fn parse_road(fields: &Fields) -> Result<ExcitationSpec, String> {
    let class = fields.choice("class", "road class", &CLASSES, |s| s.to_ascii_uppercase())?;
    let class = class.ok_or_else(|| fields.missing("class"))?;
    let model = fields.choice("model", "road model", &MODELS, |s| s.to_ascii_lowercase())?;
    let model = model.unwrap_or(RoadModel::Iso8608);
    let speed_kmh = fields.positive("speed_kmh")?;
    let from_hz = fields.optional_positive("from_hz")?;
    let to_hz = fields.optional_positive("to_hz")?;
    // The band must be non-empty with the model's defaults filled in
    // (ISO 8608: 0.011..2.83 cycles/m at the speed; shaping: 0..Nyquist).
    let (_, default_band) = road_psd(class, model, speed_kmh / 3.6);
    let (lo, hi) = (
        from_hz.unwrap_or(default_band.0),
        to_hz.unwrap_or(default_band.1),
    );
    if lo >= hi {
        return Err(format!(
            "from_hz={} must be below to_hz={} (the {} default band at speed_kmh={speed_kmh} is {}..{} Hz)",
            short(lo),
            short(hi),
            model_name(model),
            short(default_band.0),
            short(default_band.1)
        ));
    }
    Ok(ExcitationSpec::Road {
        class,
        speed_kmh,
        seed: fields.seed()?,
        model,
        from_hz,
        to_hz,
        posters: fields.posters()?,
    })
}

/// A number for a message, to 6 decimals (defaults computed from the
/// speed would print as 0.10999999999999999).
fn short(x: f64) -> String {
    if x.is_finite() {
        format!("{}", (x * 1e6).round() / 1e6)
    } else {
        format!("{x}")
    }
}

/// ` (did you mean "x"?)` for the candidate nearest `word`, if any is near.
fn did_you_mean(word: &str, candidates: &[&str]) -> String {
    candidates
        .iter()
        .map(|c| (strsim::jaro_winkler(word, c), *c))
        .filter(|(score, _)| *score > 0.7)
        .max_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, c)| format!(" (did you mean \"{c}\"?)"))
        .unwrap_or_default()
}

/// The `key=value` pairs of one SPEC, checked against its kind's keys.
struct Fields<'a> {
    kind: &'a str,
    pairs: Vec<(&'a str, &'a str)>,
}

impl<'a> Fields<'a> {
    fn split(kind: &'a str, keys: &[&str], rest: &'a str) -> Result<Fields<'a>, String> {
        let mut pairs: Vec<(&str, &str)> = Vec::new();
        for token in rest.split(',').map(str::trim).filter(|t| !t.is_empty()) {
            let Some((key, value)) = token.split_once('=') else {
                return Err(format!("\"{token}\" is not key=value"));
            };
            let (key, value) = (key.trim(), value.trim());
            if !keys.contains(&key) {
                return Err(unknown_key(kind, key, keys));
            }
            if pairs.iter().any(|(k, _)| *k == key) {
                return Err(format!("key \"{key}\" given twice"));
            }
            pairs.push((key, value));
        }
        Ok(Fields { kind, pairs })
    }

    fn raw(&self, key: &str) -> Option<&'a str> {
        self.pairs.iter().find(|(k, _)| *k == key).map(|(_, v)| *v)
    }

    fn missing(&self, key: &str) -> String {
        format!("missing key \"{key}\" for {}", self.kind)
    }

    fn optional_number(&self, key: &str) -> Result<Option<f64>, String> {
        let Some(text) = self.raw(key) else {
            return Ok(None);
        };
        let value: f64 = text
            .parse()
            .map_err(|_| format!("{key}=\"{text}\" is not a number"))?;
        if !value.is_finite() {
            return Err(format!("{key}=\"{text}\" is not a finite number"));
        }
        Ok(Some(value))
    }

    fn number(&self, key: &str) -> Result<f64, String> {
        self.optional_number(key)?.ok_or_else(|| self.missing(key))
    }

    fn optional_positive(&self, key: &str) -> Result<Option<f64>, String> {
        match self.optional_number(key)? {
            Some(value) if value <= 0.0 => Err(format!("{key}={value} must be positive")),
            other => Ok(other),
        }
    }

    fn positive(&self, key: &str) -> Result<f64, String> {
        self.optional_positive(key)?
            .ok_or_else(|| self.missing(key))
    }

    /// `from_hz` and `to_hz`, both positive, `from_hz < to_hz`.
    fn band(&self) -> Result<(f64, f64), String> {
        let (from_hz, to_hz) = (self.positive("from_hz")?, self.positive("to_hz")?);
        if from_hz >= to_hz {
            return Err(format!("from_hz={from_hz} must be below to_hz={to_hz}"));
        }
        Ok((from_hz, to_hz))
    }

    /// `seed`, a non-negative integer; 0 when absent.
    fn seed(&self) -> Result<u64, String> {
        let Some(text) = self.raw("seed") else {
            return Ok(0);
        };
        text.parse()
            .map_err(|_| format!("seed=\"{text}\" is not a non-negative integer"))
    }

    /// `posters=shared|independent`, default shared.
    fn posters(&self) -> Result<Posters, String> {
        let posters = self.choice("posters", "posters", &POSTERS, |s| s.to_ascii_lowercase())?;
        Ok(posters.unwrap_or(Posters::Shared))
    }

    /// One of named `choices`, matched after `normalise`.
    fn choice<T: Copy>(
        &self,
        key: &str,
        what: &str,
        choices: &[(&str, T)],
        normalise: fn(&str) -> String,
    ) -> Result<Option<T>, String> {
        let Some(text) = self.raw(key) else {
            return Ok(None);
        };
        let wanted = normalise(text);
        if let Some((_, value)) = choices.iter().find(|(name, _)| *name == wanted) {
            return Ok(Some(*value));
        }
        let names: Vec<&str> = choices.iter().map(|(name, _)| *name).collect();
        Err(format!(
            "unknown {what} \"{text}\"{} (one of {})",
            did_you_mean(&wanted, &names),
            names.join(", ")
        ))
    }
}

/// Unknown key: the nearest key of this kind, and which kinds do take it.
fn unknown_key(kind: &str, key: &str, keys: &[&str]) -> String {
    let owners: Vec<&str> = KINDS
        .iter()
        .filter(|(_, ks)| ks.contains(&key))
        .map(|(name, _)| *name)
        .collect();
    let owners = match owners.len() {
        0 => String::new(),
        1 => format!("; only {} takes it", owners[0]),
        _ => format!("; only {} take it", owners.join(", ")),
    };
    format!(
        "unknown key \"{key}\" for {kind}{}{owners}",
        did_you_mean(key, keys)
    )
}

fn model_name(model: RoadModel) -> &'static str {
    MODELS
        .iter()
        .find(|(_, m)| *m == model)
        .map(|(name, _)| *name)
        .unwrap_or("?")
}

impl fmt::Display for RoadClass {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let name = CLASSES
            .iter()
            .find(|(_, c)| c == self)
            .map(|(name, _)| *name);
        f.write_str(name.unwrap_or("?"))
    }
}

impl fmt::Display for RoadModel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(model_name(*self))
    }
}

/// The canonical SPEC: every key of the kind in grammar order, defaults
/// written out (`at_s`, `seed`, `model`); `sweep_s` and a road's band only
/// when given. f64 `Display` is the shortest string that parses back to
/// the same value, so `parse(display(x)) == x`.
impl fmt::Display for ExcitationSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ExcitationSpec::Sine {
                freq_hz,
                amplitude_m,
            } => {
                write!(f, "sine:freq_hz={freq_hz},amplitude_m={amplitude_m}")
            }
            ExcitationSpec::Chirp {
                from_hz,
                to_hz,
                amplitude_m,
                sweep_s,
            } => {
                write!(
                    f,
                    "chirp:from_hz={from_hz},to_hz={to_hz},amplitude_m={amplitude_m}"
                )?;
                optional(f, "sweep_s", *sweep_s)
            }
            ExcitationSpec::Step { height_m, at_s } => {
                write!(f, "step:height_m={height_m},at_s={at_s}")
            }
            ExcitationSpec::Random {
                from_hz,
                to_hz,
                rms_m,
                seed,
                posters,
            } => {
                write!(
                    f,
                    "random:from_hz={from_hz},to_hz={to_hz},rms_m={rms_m},seed={seed}"
                )?;
                independent(f, *posters)
            }
            ExcitationSpec::Road {
                class,
                speed_kmh,
                seed,
                model,
                from_hz,
                to_hz,
                posters,
            } => {
                write!(
                    f,
                    "road:class={class},speed_kmh={speed_kmh},seed={seed},model={model}"
                )?;
                optional(f, "from_hz", *from_hz)?;
                optional(f, "to_hz", *to_hz)?;
                independent(f, *posters)
            }
        }
    }
}

/// `,posters=independent` when so; the default `shared` is left out, so
/// the canonical SPEC of every run made before the key existed is kept.
fn independent(f: &mut fmt::Formatter<'_>, posters: Posters) -> fmt::Result {
    match posters {
        Posters::Independent => f.write_str(",posters=independent"),
        Posters::Shared => Ok(()),
    }
}

fn optional(f: &mut fmt::Formatter<'_>, key: &str, value: Option<f64>) -> fmt::Result {
    match value {
        Some(value) => write!(f, ",{key}={value}"),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parsed(spec: &str) -> ExcitationSpec {
        spec.parse().unwrap_or_else(|e| panic!("{e}"))
    }

    fn error(spec: &str) -> String {
        match spec.parse::<ExcitationSpec>() {
            Ok(x) => panic!("{spec} parsed as {x:?}"),
            Err(e) => e.to_string(),
        }
    }

    /// The message names the SPEC, contains `what` and quotes the grammar.
    fn assert_error(spec: &str, what: &str) {
        let message = error(spec);
        assert!(
            message.starts_with(&format!("bad excitation \"{spec}\": ")),
            "{message}"
        );
        assert!(message.contains(what), "{message:?} lacks {what:?}");
        assert!(
            message.ends_with(&format!(". Accepted: {ACCEPTED}")),
            "{message}"
        );
    }

    #[test]
    fn parses_every_kind() {
        assert_eq!(
            parsed("sine:freq_hz=9.65,amplitude_m=0.035"),
            ExcitationSpec::Sine {
                freq_hz: 9.65,
                amplitude_m: 0.035
            }
        );
        assert_eq!(
            parsed("chirp:from_hz=1,to_hz=30,amplitude_m=0.002"),
            ExcitationSpec::Chirp {
                from_hz: 1.0,
                to_hz: 30.0,
                amplitude_m: 0.002,
                sweep_s: None
            }
        );
        assert_eq!(
            parsed("chirp:from_hz=1,to_hz=30,amplitude_m=0.002,sweep_s=12.5"),
            ExcitationSpec::Chirp {
                from_hz: 1.0,
                to_hz: 30.0,
                amplitude_m: 0.002,
                sweep_s: Some(12.5)
            }
        );
        assert_eq!(
            parsed("step:height_m=0.01"),
            ExcitationSpec::Step {
                height_m: 0.01,
                at_s: 0.0
            }
        );
        assert_eq!(
            parsed("step:height_m=-0.01,at_s=0.5"),
            ExcitationSpec::Step {
                height_m: -0.01,
                at_s: 0.5
            }
        );
        assert_eq!(
            parsed("random:from_hz=1,to_hz=30,rms_m=0.002,seed=7"),
            ExcitationSpec::Random {
                from_hz: 1.0,
                to_hz: 30.0,
                rms_m: 0.002,
                seed: 7,
                posters: Posters::Shared
            }
        );
        assert_eq!(
            parsed("road:class=C,speed_kmh=20,seed=7"),
            ExcitationSpec::Road {
                class: RoadClass::C,
                speed_kmh: 20.0,
                seed: 7,
                model: RoadModel::Iso8608,
                from_hz: None,
                to_hz: None,
                posters: Posters::Shared
            }
        );
        assert_eq!(
            parsed("road:class=h,speed_kmh=90,model=Shaping,from_hz=0.5,to_hz=40"),
            ExcitationSpec::Road {
                class: RoadClass::H,
                speed_kmh: 90.0,
                seed: 0,
                model: RoadModel::Shaping,
                from_hz: Some(0.5),
                to_hz: Some(40.0),
                posters: Posters::Shared
            }
        );
    }

    #[test]
    fn seeds_default_to_zero_and_whitespace_is_ignored() {
        let x = parsed(" random: from_hz = 1 , to_hz=30, rms_m=0.002 ");
        assert_eq!(
            x,
            ExcitationSpec::Random {
                from_hz: 1.0,
                to_hz: 30.0,
                rms_m: 0.002,
                seed: 0,
                posters: Posters::Shared
            }
        );
    }

    #[test]
    fn canonical_round_trip() {
        let specs = [
            "sine:freq_hz=9.65,amplitude_m=0.035",
            "chirp:from_hz=1,to_hz=30,amplitude_m=0.002",
            "chirp:from_hz=0.1,to_hz=3e1,amplitude_m=2e-3,sweep_s=7.25",
            "step:height_m=0.01",
            "step:height_m=-0.3333333333333333,at_s=-1.5",
            "random:from_hz=1,to_hz=30,rms_m=0.002,seed=18446744073709551615",
            "random:from_hz=1,to_hz=30,rms_m=0.002",
            "road:class=C,speed_kmh=20,seed=7",
            "road:class=A,speed_kmh=0.1,model=shaping,to_hz=12",
            "road:class=G,speed_kmh=130,seed=3,model=iso8608,from_hz=0.7,to_hz=45",
        ];
        for spec in specs {
            let x = parsed(spec);
            let canonical = x.to_string();
            assert_eq!(parsed(&canonical), x, "{spec} -> {canonical}");
            // Canonical text is a fixed point.
            assert_eq!(parsed(&canonical).to_string(), canonical);
        }
        assert_eq!(
            parsed("road:class=c,speed_kmh=20").to_string(),
            "road:class=C,speed_kmh=20,seed=0,model=iso8608"
        );
        assert_eq!(
            parsed("step:height_m=1e-2").to_string(),
            "step:height_m=0.01,at_s=0"
        );
    }

    #[test]
    fn unknown_key_gives_nearest_key() {
        let spec = "sine:freq=9";
        let message = error(spec);
        assert_eq!(
            message,
            format!(
                "bad excitation \"{spec}\": unknown key \"freq\" for sine (did you mean \"freq_hz\"?). Accepted: {ACCEPTED}"
            )
        );
        assert_error(
            "chirp:from_hz=1,to_hz=30,amplitude=1",
            "(did you mean \"amplitude_m\"?)",
        );
        assert_error(
            "sine:freq_hz=1,amplitude_m=1,speed_kmh=20",
            "only road takes it",
        );
        assert_error(
            "sine:freq_hz=1,amplitude_m=1,rms_m=2",
            "only random takes it",
        );
    }

    #[test]
    fn unknown_kind_gives_nearest_kind() {
        assert_error(
            "sin:freq_hz=1,amplitude_m=1",
            "unknown kind \"sin\" (did you mean \"sine\"?)",
        );
        assert_error("", "unknown kind \"\"");
        assert_error("impulse:height_m=1", "unknown kind \"impulse\"");
    }

    #[test]
    fn missing_keys() {
        assert_error("sine:freq_hz=9", "missing key \"amplitude_m\" for sine");
        assert_error("sine", "missing key \"freq_hz\" for sine");
        assert_error("road:speed_kmh=20", "missing key \"class\" for road");
        assert_error("road:class=B", "missing key \"speed_kmh\" for road");
        assert_error(
            "random:from_hz=1,to_hz=2",
            "missing key \"rms_m\" for random",
        );
    }

    #[test]
    fn bad_numbers() {
        assert_error(
            "sine:freq_hz=abc,amplitude_m=1",
            "freq_hz=\"abc\" is not a number",
        );
        assert_error(
            "sine:freq_hz=inf,amplitude_m=1",
            "freq_hz=\"inf\" is not a finite number",
        );
        assert_error("sine:freq_hz=NaN,amplitude_m=1", "is not a finite number");
        assert_error(
            "sine:freq_hz=,amplitude_m=1",
            "freq_hz=\"\" is not a number",
        );
        assert_error("sine:freq_hz", "\"freq_hz\" is not key=value");
        assert_error(
            "random:from_hz=1,to_hz=2,rms_m=1,seed=-1",
            "seed=\"-1\" is not a non-negative integer",
        );
        assert_error(
            "sine:freq_hz=1,freq_hz=2,amplitude_m=1",
            "key \"freq_hz\" given twice",
        );
    }

    #[test]
    fn non_positive_values() {
        assert_error("sine:freq_hz=0,amplitude_m=1", "freq_hz=0 must be positive");
        assert_error(
            "sine:freq_hz=1,amplitude_m=-1",
            "amplitude_m=-1 must be positive",
        );
        assert_error(
            "random:from_hz=1,to_hz=2,rms_m=0",
            "rms_m=0 must be positive",
        );
        assert_error("road:class=A,speed_kmh=-5", "speed_kmh=-5 must be positive");
        assert_error(
            "chirp:from_hz=1,to_hz=2,amplitude_m=1,sweep_s=0",
            "sweep_s=0 must be positive",
        );
        assert_error(
            "road:class=A,speed_kmh=5,from_hz=0",
            "from_hz=0 must be positive",
        );
    }

    #[test]
    fn empty_bands() {
        assert_error(
            "chirp:from_hz=30,to_hz=1,amplitude_m=1",
            "from_hz=30 must be below to_hz=1",
        );
        assert_error(
            "random:from_hz=5,to_hz=5,rms_m=1",
            "from_hz=5 must be below to_hz=5",
        );
        // 36 km/h = 10 m/s: the ISO band is 0.11..28.3 Hz.
        assert_error(
            "road:class=A,speed_kmh=36,from_hz=30",
            "from_hz=30 must be below to_hz=28.3 (the iso8608 default band at speed_kmh=36 is 0.11..28.3 Hz)",
        );
        assert_error(
            "road:class=A,speed_kmh=36,to_hz=0.1",
            "from_hz=0.11 must be below to_hz=0.1",
        );
    }

    #[test]
    fn posters_are_shared_unless_told_and_only_random_and_road_take_them() {
        let x = parsed("random:from_hz=1,to_hz=30,rms_m=0.002,seed=4,posters=Independent");
        assert!(matches!(
            x,
            ExcitationSpec::Random {
                seed: 4,
                posters: Posters::Independent,
                ..
            }
        ));
        assert_eq!(
            x.to_string(),
            "random:from_hz=1,to_hz=30,rms_m=0.002,seed=4,posters=independent"
        );
        let road = parsed("road:class=C,speed_kmh=40,posters=independent");
        assert_eq!(
            road.to_string(),
            "road:class=C,speed_kmh=40,seed=0,model=iso8608,posters=independent"
        );
        assert_eq!(parsed(&road.to_string()), road);
        // The default is left out of the canonical text.
        assert_eq!(
            parsed("road:class=C,speed_kmh=40,posters=shared").to_string(),
            "road:class=C,speed_kmh=40,seed=0,model=iso8608"
        );
        assert_error(
            "random:from_hz=1,to_hz=30,rms_m=0.002,posters=own",
            "unknown posters \"own\" (one of shared, independent)",
        );
        assert_error(
            "sine:freq_hz=1,amplitude_m=1,posters=independent",
            "unknown key \"posters\" for sine",
        );
    }

    #[test]
    fn unknown_class_and_model() {
        assert_error(
            "road:class=Z,speed_kmh=20",
            "unknown road class \"Z\" (one of A, B, C, D, E, F, G, H)",
        );
        assert_error(
            "road:class=A,speed_kmh=20,model=shape",
            "unknown road model \"shape\" (did you mean \"shaping\"?) (one of iso8608, shaping)",
        );
    }
}
