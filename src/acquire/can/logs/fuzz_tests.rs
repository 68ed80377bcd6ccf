//! Seeded fuzzing of every CAN log reader: hundreds of mutated inputs per
//! parser (byte flips, truncations, inserted garbage, huge length fields)
//! from real seed files. Each must end with frames, counted rejections or
//! an I/O error: never a panic, never a hang (every loop is bounded by the
//! input), and the counts must stay consistent.

use super::{CanLogFormat, CanLogReader};

const CASES: usize = 300;

/// xorshift64*: seeded, no dependency.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

fn mutate(seed: &[u8], rng: &mut Rng) -> Vec<u8> {
    let mut v = seed.to_vec();
    for _ in 0..1 + rng.below(6) {
        match rng.below(6) {
            0 if !v.is_empty() => {
                let i = rng.below(v.len());
                v[i] ^= 1 << rng.below(8);
            }
            1 => v.truncate(rng.below(v.len() + 1)),
            2 => {
                let i = rng.below(v.len() + 1);
                let junk: Vec<u8> = (0..rng.below(40)).map(|_| rng.next() as u8).collect();
                v.splice(i..i, junk);
            }
            3 if v.len() >= 4 => {
                // A length or count field gone wild.
                let i = rng.below(v.len() - 3);
                let big = [u32::MAX, 0x7FFF_FFFF, 0x0100_0000, 0, 15, 17][rng.below(6)];
                v[i..i + 4].copy_from_slice(&big.to_le_bytes());
            }
            4 if !v.is_empty() => {
                let i = rng.below(v.len());
                let n = rng.below(v.len() - i).min(64);
                let copy = v[i..i + n].to_vec();
                let j = rng.below(v.len() + 1);
                v.splice(j..j, copy);
            }
            _ if !v.is_empty() => {
                let i = rng.below(v.len());
                v[i] = b" \n;#()x.0123456789ABCDEFdrR,\t-[]"[rng.below(32)];
            }
            _ => {}
        }
    }
    v
}

fn run(format: CanLogFormat, input: &[u8]) {
    let mut r = CanLogReader::new(format, input);
    let mut frames = 0usize;
    while let Some(f) = r.next_frame().expect("a slice does not fail") {
        assert!(f.frame.len <= 64 && f.frame.payload().len() <= 64);
        frames += 1;
        assert!(frames <= input.len() + 1, "more frames than bytes");
    }
    let rep = r.report();
    assert!(rep.rejected <= rep.read, "{rep:?}");
    assert_eq!(rep.rejected == 0, rep.first_rejected.is_none());
    assert!(r.take_messages().len() <= super::MAX_KEPT_REJECTIONS);
}

fn fuzz(format: CanLogFormat, seeds: &[&[u8]], seed: u64) {
    let mut rng = Rng(seed);
    for case in 0..CASES {
        let s = seeds[case % seeds.len()];
        let input = mutate(s, &mut rng);
        run(format, &input);
    }
    // Pure garbage and empty input too.
    run(format, b"");
    let garbage: Vec<u8> = (0..4096).map(|_| rng.next() as u8).collect();
    run(format, &garbage);
}

macro_rules! corpus {
    ($name:literal) => {
        include_bytes!(concat!("../../../../tests/data/corpus/", $name))
    };
}

#[test]
fn asc_fuzz() {
    let seeds: [&[u8]; 4] = [
        corpus!("python-can/logfile.asc"),
        corpus!("python-can/test_CanFdMessage64.asc"),
        corpus!("python-can/test_CanErrorFrames.asc"),
        corpus!("python-can/issue_1299.asc"),
    ];
    fuzz(CanLogFormat::Asc, &seeds, 0xA5C);
}

#[test]
fn blf_fuzz() {
    let seeds: [&[u8]; 5] = [
        corpus!("python-can/test_CanMessage.blf"),
        corpus!("python-can/test_CanFdMessage64.blf"),
        corpus!("python-can/test_CanErrorFrameExt.blf"),
        corpus!("python-can/issue_1905.blf"),
        corpus!("vehicle/vehicle.blf"),
    ];
    fuzz(CanLogFormat::Blf, &seeds, 0xB1F);
}

#[test]
fn trc_fuzz() {
    let seeds: [&[u8]; 4] = [
        corpus!("python-can/test_CanMessage_V1_0_BUS1.trc"),
        corpus!("python-can/test_CanMessage_V1_3.trc"),
        corpus!("python-can/test_CanMessage_V2_1.trc"),
        corpus!("python-can/test_CanMessage_V2_0_BUS1.trc"),
    ];
    fuzz(CanLogFormat::Trc, &seeds, 0x72C);
}

#[test]
fn python_can_csv_fuzz() {
    let seeds: [&[u8]; 1] = [corpus!("vehicle/vehicle.csv")];
    fuzz(CanLogFormat::PythonCanCsv, &seeds, 0xC5F);
}

#[test]
fn candump_fuzz() {
    let console = b" (1436509052.249713)  vcan0  123   [8]  11 22 33 44 55 66 77 88\n  can0  1F334455   [4]  01 02 03 04\n  can1  TX B -  123  [12]  00 01 02 03 04 05 06 07 08 09 0A 0B\n  vcan0  123   [4]  remote request\n";
    let seeds: [&[u8]; 2] = [corpus!("vehicle/vehicle.log"), console];
    fuzz(CanLogFormat::Candump, &seeds, 0xCD);
}

#[test]
fn detection_fuzz() {
    let mut rng = Rng(0xDE7);
    let seeds: [&[u8]; 4] = [
        corpus!("vehicle/vehicle.blf"),
        corpus!("vehicle/vehicle.asc"),
        corpus!("vehicle/vehicle.trc"),
        corpus!("vehicle/vehicle.log"),
    ];
    for case in 0..CASES {
        let input = mutate(seeds[case % 4], &mut rng);
        let head = &input[..input.len().min(crate::acquire::detect::HEAD_BYTES)];
        let _ = crate::acquire::detect::detect(head);
    }
}
