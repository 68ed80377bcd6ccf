//! `rigscope study ... --plot FILE.png` at the process boundary: every
//! study with a figure writes a PNG that the `png` crate's decoder reads,
//! of the size the figure is drawn at, with its text drawn (dark pixels
//! where the title and the axis labels stand, which a figure without text
//! leaves white); an SVG of the same study is still written; any other
//! file name ending is refused before the study runs, naming the two that
//! are drawn.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_rigscope");
/// The size of every one-panel figure (`study::plot`).
const SIZE: (u32, u32) = (900, 560);

fn scratch(name: &str) -> PathBuf {
    let dir =
        std::env::temp_dir().join(format!("rigscope-study-plot-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn run(args: &[&str]) -> Output {
    Command::new(BIN).args(args).output().expect("run rigscope")
}

fn run_ok(args: &[&str]) -> Output {
    let out = run(args);
    assert!(
        out.status.success(),
        "rigscope {}: {}",
        args.join(" "),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// An RGB image as the independent decoder reads it.
struct Image {
    width: u32,
    height: u32,
    rgb: Vec<u8>,
}

impl Image {
    fn pixel(&self, x: u32, y: u32) -> [u8; 3] {
        let i = 3 * (y as usize * self.width as usize + x as usize);
        [self.rgb[i], self.rgb[i + 1], self.rgb[i + 2]]
    }

    /// Pixels darker than mid grey in every channel (black text, black
    /// axis lines) within `xs` x `ys`.
    fn dark_in(&self, xs: std::ops::Range<u32>, ys: std::ops::Range<u32>) -> usize {
        ys.flat_map(|y| xs.clone().map(move |x| (x, y)))
            .filter(|&(x, y)| self.pixel(x, y).iter().all(|&c| c < 100))
            .count()
    }
}

/// The file's signature and IHDR read by hand, then the pixels through
/// the `png` crate's decoder.
fn read_png(path: &Path) -> Image {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(
        &bytes[..8],
        b"\x89PNG\r\n\x1a\n",
        "{}: no PNG signature",
        path.display()
    );
    assert_eq!(
        &bytes[12..16],
        b"IHDR",
        "{}: IHDR is not the first chunk",
        path.display()
    );
    let be = |at: usize| u32::from_be_bytes(bytes[at..at + 4].try_into().unwrap());
    let (width, height) = (be(16), be(20));
    let mut reader = png::Decoder::new(std::io::Cursor::new(&bytes))
        .read_info()
        .unwrap();
    let mut rgb = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut rgb).unwrap();
    assert_eq!((info.width, info.height), (width, height));
    assert_eq!(info.color_type, png::ColorType::Rgb);
    rgb.truncate(info.buffer_size());
    Image { width, height, rgb }
}

/// The title band (above the chart; only the caption is drawn there) and
/// the y tick labels and description (left of the y axis) hold text: a
/// glyph's worth of dark pixels at least in each.
fn assert_text_drawn(img: &Image, what: &str) {
    let title = img.dark_in(0..img.width, 0..38);
    let y_labels = img.dark_in(0..75, 60..img.height - 80);
    assert!(title > 40, "{what}: {title} dark pixels in the title band");
    assert!(
        y_labels > 40,
        "{what}: {y_labels} dark pixels left of the y axis"
    );
}

fn study_png(name: &str, args: &[&str], size: (u32, u32)) {
    let dir = scratch(name);
    let png = dir.join(format!("{name}.png"));
    let mut all = vec!["study"];
    all.extend_from_slice(args);
    all.extend_from_slice(&["--plot", png.to_str().unwrap()]);
    let out = run_ok(&all);
    assert!(!out.stdout.is_empty(), "{name}: no result on stdout");
    let img = read_png(&png);
    assert_eq!((img.width, img.height), size, "{name}");
    assert_text_drawn(&img, name);
    // The same study's SVG: the figure code is shared, so the same labels.
    let svg = dir.join(format!("{name}.svg"));
    *all.last_mut().unwrap() = svg.to_str().unwrap();
    run_ok(&all);
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(
        text.starts_with("<svg") && text.contains("<text"),
        "{name}: {}",
        &text[..80]
    );
    let _ = std::fs::remove_dir_all(&dir);
}

const HALBACH: [&str; 4] = ["--rig", "thesis-2dof-halbach", "--amplitude-m", "0.002"];

#[test]
fn sweep_draws_a_png() {
    let mut args = vec!["sweep"];
    args.extend_from_slice(&HALBACH);
    args.extend_from_slice(&[
        "--param", "windings", "--from", "1", "--to", "10", "--points", "5",
    ]);
    study_png("sweep", &args, SIZE);
}

#[test]
fn contour_draws_a_png() {
    let mut args = vec!["sweep"];
    args.extend_from_slice(&HALBACH);
    args.extend_from_slice(&[
        "--coil-length-m",
        "110.2",
        "--param",
        "field_t",
        "--from",
        "0.1",
        "--to",
        "1.3",
        "--points",
        "8",
        "--param2",
        "coil_length_m",
        "--from2",
        "50",
        "--to2",
        "400",
        "--points2",
        "8",
        "--freq-points",
        "80",
    ]);
    study_png("contour", &args, SIZE);
}

#[test]
fn montecarlo_draws_a_png() {
    let args = [
        "montecarlo",
        "--rig",
        "quarter-car-direct",
        "--amplitude-m",
        "0.035",
        "--vary",
        "model.m1_kg=20%",
        "--samples",
        "40",
        "--freq-points",
        "80",
    ];
    study_png("montecarlo", &args, SIZE);
}

#[test]
fn taguchi_draws_a_png() {
    let mut args = vec!["taguchi"];
    args.extend_from_slice(&HALBACH);
    args.extend_from_slice(&[
        "--design",
        "L4",
        "--factor",
        "harvester.bl_tm=2,3.6",
        "--factor",
        "model.k2_n_per_m=1500,2100",
        "--freq-points",
        "80",
    ]);
    // Two target metrics by default: a panel each, 300 px, and the title.
    study_png("taguchi", &args, (SIZE.0, 60 + 2 * 300));
}

#[test]
fn road_draws_a_png() {
    let args = [
        "road",
        "--rig",
        "quarter-car-indirect",
        "--class",
        "B,C",
        "--duration-s",
        "8",
        "--seeds",
        "1",
        "--settle-s",
        "1",
    ];
    study_png("road", &args, SIZE);
}

#[test]
fn optimize_says_it_draws_no_figure_and_writes_none() {
    let dir = scratch("optimize");
    let png = dir.join("opt.png");
    let mut args = vec!["study", "optimize"];
    args.extend_from_slice(&HALBACH);
    args.extend_from_slice(&[
        "--param",
        "harvester.load_resistance_ohm",
        "--from",
        "1",
        "--to",
        "100",
        "--grid",
        "5",
        "--freq-points",
        "80",
        "--plot",
        png.to_str().unwrap(),
    ]);
    let out = run_ok(&args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("optimize draws no figure"), "{err}");
    assert!(!png.exists());
    let _ = std::fs::remove_dir_all(&dir);
}

/// Other endings are refused before the study runs (nothing on stdout,
/// no file), naming what is drawn.
#[test]
fn other_figure_formats_are_refused_naming_svg_and_png() {
    let dir = scratch("refused");
    for (study, name) in [
        ("sweep", "fig.jpg"),
        ("montecarlo", "fig.gif"),
        ("taguchi", "fig.bmp"),
        ("sweep", "fig"),
    ] {
        let path = dir.join(name);
        let mut args = vec!["study", study];
        args.extend_from_slice(&HALBACH);
        args.extend_from_slice(&["--plot", path.to_str().unwrap()]);
        args.extend_from_slice(match study {
            "sweep" => &["--param", "windings", "--from", "1", "--to", "2"][..],
            "montecarlo" => &["--vary", "model.m1_kg=20%"][..],
            _ => &["--factor", "harvester.bl_tm=2,3", "--design", "L4"][..],
        });
        let out = run(&args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            !out.status.success(),
            "{study} --plot {name}: exit 0\n{err}"
        );
        assert!(
            err.contains(name) && err.contains(".svg or .png"),
            "{study} --plot {name}: {err}"
        );
        assert!(
            out.stdout.is_empty(),
            "{study} --plot {name}: the study ran"
        );
        assert!(!path.exists());
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// An existing figure is kept unless `--force`, as every other output,
/// and refused before the study runs.
#[test]
fn an_existing_figure_is_kept_without_force() {
    let dir = scratch("force");
    let path = dir.join("b.svg");
    std::fs::write(&path, "keep me").unwrap();
    let mut args = vec!["study", "sweep"];
    args.extend_from_slice(&HALBACH);
    args.extend_from_slice(&[
        "--param",
        "windings",
        "--from",
        "1",
        "--to",
        "2",
        "--points",
        "3",
        "--plot",
        path.to_str().unwrap(),
    ]);
    let out = run(&args);
    assert!(!out.status.success());
    assert!(out.stdout.is_empty(), "the study ran before the refusal");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("b.svg already exists; pass --force to overwrite it"),
        "{err}"
    );
    assert_eq!(std::fs::read_to_string(&path).unwrap(), "keep me");
    args.push("--force");
    run_ok(&args);
    assert!(std::fs::read_to_string(&path).unwrap().contains("<svg"));
    let _ = std::fs::remove_dir_all(&dir);
}
