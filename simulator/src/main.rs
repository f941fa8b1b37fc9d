//! `kinogram-sim`: the simulator's command line. Every failure is one line on
//! stderr naming the input and the problem, with exit status 2.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand};
use kinogram::config::{BoardConfig, LandmarkModel};
use kinogram::firmware::present::CardPresenter;
use kinogram_hal::{ErrorKind, FrameSource};
use kinogram_sim::imagedir::ImageDirSource;
use kinogram_sim::run::{parse_fps, run_source_with, sim_board, DetectorChoice, RunOptions};
use kinogram_sim::synth::{parse_exercises, write_clip, SynthOptions};
use kinogram_sim::y4m::Y4mSource;
use kinogram_sim::{eval, SimError};

/// `println!` that ignores a closed stdout (`kinogram-sim eval … | head`):
/// the reader has what it wanted, so the command neither panics nor fails.
macro_rules! out {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($arg)*);
    }};
}

/// Kinogram simulator: synthetic clips, runs of the pipeline, scoring.
#[derive(Parser)]
#[command(version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Synthesise an exercise clip with exact ground truth.
    Synth(SynthArgs),
    /// Run the pipeline over a clip and write DIR/report.json.
    Run(RunArgs),
    /// Score a report.json against a truth.json; prints JSON.
    Eval {
        /// The report.json written by `run`.
        report: PathBuf,
        /// The truth.json of the clip.
        truth: PathBuf,
    },
    /// Dense optical flow between two PNG frames, as Middlebury .flo.
    Flow {
        /// The earlier frame.
        a: PathBuf,
        /// The later frame.
        b: PathBuf,
        /// Where to write the .flo file.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Time N runs on the pair (I/O excluded); prints `median_ms: X` last.
        #[arg(long)]
        bench: Option<usize>,
    },
    /// Run the whole appliance on simulated devices: the clip as the
    /// camera, a scripted button, a PNG panel and printer, the archive.
    Device(DeviceArgs),
    /// Synthesise a short clip, run everything, write ./kinogram-out/.
    Demo {
        /// Output folder.
        #[arg(long, default_value = "kinogram-out")]
        out: PathBuf,
    },
    /// Copy every session of an archive not yet exported into a folder,
    /// verify it and mark it exported (what the board does with a USB stick).
    Export {
        /// The session archive (a board's storage folder).
        #[arg(long)]
        archive: PathBuf,
        /// The export folder (created if missing).
        #[arg(long)]
        to: PathBuf,
    },
    /// Delete the sessions of an archive older than DAYS (the board's
    /// retention), exported or not.
    Prune {
        /// The session archive.
        #[arg(long)]
        archive: PathBuf,
        /// Retention period in whole days, at least 1.
        #[arg(long, allow_hyphen_values = true)]
        older_than: String,
        /// The time to judge ages at: YYYY-MM-DD[ HH:MM] UTC or Unix seconds
        /// (default: this machine's clock).
        #[arg(long)]
        now: Option<String>,
    },
}

#[derive(Args)]
struct SynthArgs {
    /// Exercises to play one after another, comma-separated: arm-raise,
    /// bicep-curl, squat, jumping-jack, knee-raise, side-bend.
    #[arg(long, default_value = "arm-raise")]
    exercise: String,
    /// Repetitions of each exercise.
    #[arg(long, default_value_t = 3)]
    reps: u32,
    /// Frame size WxH (even).
    #[arg(long, default_value = "320x240")]
    size: String,
    /// Frame rate: 25, 29.97 or 30000/1001.
    #[arg(long, default_value = "25")]
    fps: String,
    /// Seed of every random choice.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Gaussian noise sigma on each RGB channel, in grey levels.
    #[arg(long, default_value_t = 0.0)]
    noise: f64,
    /// Hand-held camera shake amplitude in pixels.
    #[arg(long, default_value_t = 0.0)]
    shake: f64,
    /// Moving objects in the background.
    #[arg(long)]
    clutter: bool,
    /// Camera view: front or side.
    #[arg(long, default_value = "front")]
    view: String,
    /// Seconds of empty scene before the person walks in.
    #[arg(long, default_value_t = 0.0)]
    lead_in: f64,
    /// 2 adds a therapist standing by at the side.
    #[arg(long, default_value_t = 1)]
    people: u32,
    /// The clip, as Y4M.
    #[arg(long)]
    out: PathBuf,
    /// The ground truth, as truth.json.
    #[arg(long)]
    truth: PathBuf,
    /// The person's mask, as a Cmono Y4M (255 = person).
    #[arg(long)]
    mask: Option<PathBuf>,
}

#[derive(Args)]
struct DeviceArgs {
    /// Board configuration (default: the built-in sim board).
    #[arg(long)]
    board: Option<PathBuf>,
    /// The camera: a .y4m file, `-` for Y4M on stdin, or a frame folder.
    #[arg(long)]
    input: String,
    /// Frame rate of a frame folder.
    #[arg(long, default_value = "25")]
    fps: String,
    /// Button script, e.g. "press@1.0,press@6.5,press@9,long@12".
    #[arg(long)]
    button: String,
    /// Output folder: display/, prints/, archive/.
    #[arg(long)]
    out: PathBuf,
    /// Wall time of the simulated board's clock (default: not synchronised,
    /// so cards say "time unknown").
    #[arg(long)]
    time: Option<String>,
    /// Body-part detector: landmark, classical, both or none.
    #[arg(long, default_value = "landmark")]
    detector: String,
    /// Landmark network: lite or full (default: the board's).
    #[arg(long)]
    model: Option<String>,
    /// Hold a QR card up to the camera: CODE@TIME shows a card with the
    /// text CODE (a patient code such as KG-0000012, or any other text)
    /// from TIME seconds for 3 s. May be repeated.
    #[arg(long)]
    qr: Vec<String>,
}

#[derive(Args)]
struct RunArgs {
    /// A .y4m file, `-` for Y4M on stdin, or a folder of PNG/JPEG frames.
    input: String,
    /// Output folder for report.json.
    #[arg(long)]
    out: PathBuf,
    /// Frame rate of a frame folder (a Y4M carries its own).
    #[arg(long, default_value = "25")]
    fps: String,
    /// Board configuration (default: the built-in sim board).
    #[arg(long)]
    board: Option<PathBuf>,
    /// Also write the e-ink renderings of the cards as PNG.
    #[arg(long)]
    eink: bool,
    /// Also write the 58 mm thermal prints of the cards as PNG.
    #[arg(long)]
    print: bool,
    /// Also write the point trajectories of every sub-action under `tracks`.
    #[arg(long)]
    tracks: bool,
    /// Date and time of the recording for the card headers (default:
    /// "time unknown").
    #[arg(long)]
    time: Option<String>,
    /// Body-part detector: landmark (the integer BlazePose network),
    /// classical (model-free), both (the network, with the classical
    /// candidates where it is unsure) or none.
    #[arg(long, default_value = "landmark")]
    detector: String,
    /// Landmark network: lite or full (default: the board's, lite on the
    /// built-in sim board).
    #[arg(long)]
    model: Option<String>,
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return ExitCode::from(code);
        }
    };
    let result = match cli.command {
        Command::Synth(a) => synth(&a),
        Command::Run(a) => run(&a),
        Command::Eval { report, truth } => eval_cmd(&report, &truth),
        Command::Flow { a, b, out, bench } => {
            kinogram_sim::flowcmd::flow_command(&a, &b, out.as_deref(), bench).map(|text| {
                if !text.is_empty() {
                    out!("{}", text.trim_end());
                }
            })
        }
        Command::Device(a) => device(&a),
        Command::Demo { out } => demo(&out),
        Command::Export { archive, to } => {
            kinogram_sim::archive_cmd::export_command(&archive, &to).map(|t| out!("{t}"))
        }
        Command::Prune {
            archive,
            older_than,
            now,
        } => kinogram_sim::archive_cmd::prune_command(&archive, &older_than, now.as_deref())
            .map(|t| out!("{t}")),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}

fn synth_options(a: &SynthArgs) -> Result<SynthOptions, SimError> {
    let (w, h) = a
        .size
        .split_once('x')
        .and_then(|(w, h)| Some((w.parse().ok()?, h.parse().ok()?)))
        .ok_or_else(|| SimError::format("--size", format!("'{}' is not WxH", a.size)))?;
    Ok(SynthOptions {
        exercises: parse_exercises(&a.exercise)?,
        reps: a.reps,
        width: w,
        height: h,
        fps: parse_fps(&a.fps)?,
        seed: a.seed,
        noise: a.noise,
        shake: a.shake,
        clutter: a.clutter,
        view: a.view.parse()?,
        lead_in: a.lead_in,
        people: a.people,
    })
}

fn synth(a: &SynthArgs) -> Result<(), SimError> {
    let opts = synth_options(a)?;
    write_clip(&opts, &a.out, &a.truth, a.mask.as_deref())
}

/// Opens `input`: `-` or a file is Y4M, a folder is a frame sequence.
fn open_input(input: &str, fps: &str) -> Result<Box<dyn FrameSource<Error = SimError>>, SimError> {
    let path = Path::new(input);
    if input != "-" && path.is_dir() {
        Ok(Box::new(ImageDirSource::open(path, parse_fps(fps)?)?))
    } else {
        Ok(Box::new(Y4mSource::open(path)?))
    }
}

fn device(a: &DeviceArgs) -> Result<(), SimError> {
    let board = with_model(load_board(a.board.as_deref())?, a.model.as_deref())?;
    let choice = DetectorChoice::parse(&a.detector)?;
    let mut src = open_input(&a.input, &a.fps)?;
    let detector = choice.build(&board, src.format());
    let presenter = CardPresenter::new(board.display.port.is_some());
    let camera = kinogram_sim::qrscene::QrScene::from_specs(src.as_mut(), &a.qr)?;
    let outcome = kinogram_sim::device::run_device(
        &board,
        camera,
        &a.button,
        &a.out,
        detector,
        a.time.clone(),
        presenter,
    )?;
    out!(
        "{}: {} session(s) archived in {}, {} cancelled, {} card(s) printed, {} screen(s) shown",
        a.input,
        outcome.archived,
        a.out.join("archive").display(),
        outcome.cancelled,
        outcome.printed,
        outcome.screens
    );
    Ok(())
}

/// `board` with its landmark network replaced by `--model`, if given.
fn with_model(mut board: BoardConfig, model: Option<&str>) -> Result<BoardConfig, SimError> {
    if let Some(m) = model {
        board.landmark.model = LandmarkModel::parse(m)
            .ok_or_else(|| SimError::format("--model", format!("'{m}': expected lite or full")))?;
    }
    Ok(board)
}

fn load_board(board: Option<&Path>) -> Result<BoardConfig, SimError> {
    match board {
        None => Ok(sim_board()),
        Some(p) => BoardConfig::load(p).map_err(|e| SimError {
            input: p.display().to_string(),
            message: e.to_string(),
            kind: ErrorKind::Format,
        }),
    }
}

fn run(a: &RunArgs) -> Result<(), SimError> {
    let board = with_model(load_board(a.board.as_deref())?, a.model.as_deref())?;
    let detector = DetectorChoice::parse(&a.detector)?;
    let mut src = open_input(&a.input, &a.fps)?;
    let opts = RunOptions {
        detector,
        eink: a.eink,
        print: a.print,
        time: a.time.clone(),
        tracks: a.tracks,
    };
    let report = run_source_with(src.as_mut(), &a.input, &board, &a.out, true, &opts)?;
    let segments = report.segments.as_ref().map_or(0, Vec::len);
    out!(
        "{}: {} frames, {} segments -> {}",
        a.input,
        report.input.frames,
        segments,
        a.out.join("report.json").display()
    );
    Ok(())
}

fn eval_cmd(report: &Path, truth: &Path) -> Result<(), SimError> {
    let e = eval::eval_files(report, truth)?;
    let text = serde_json::to_string_pretty(&e)
        .map_err(|err| SimError::format(report.display(), err.to_string()))?;
    out!("{text}");
    Ok(())
}

fn demo(out: &Path) -> Result<(), SimError> {
    std::fs::create_dir_all(out).map_err(|e| SimError::io(out.display(), &e))?;
    let opts = SynthOptions {
        exercises: parse_exercises("arm-raise,squat")?,
        reps: 2,
        ..SynthOptions::default()
    };
    let clip = out.join("clip.y4m");
    let truth = out.join("truth.json");
    let mask = out.join("mask.y4m");
    write_clip(&opts, &clip, &truth, Some(&mask))?;
    let name = clip.display().to_string();
    let mut src = Y4mSource::open(&clip)?;
    let opts = RunOptions {
        detector: DetectorChoice::Landmark,
        ..RunOptions::default()
    };
    let report = run_source_with(&mut src, &name, &sim_board(), out, false, &opts)?;
    let e = eval::eval_files(&out.join("report.json"), &truth)?;
    let eval_path = out.join("eval.json");
    let text = serde_json::to_string_pretty(&e)
        .map_err(|err| SimError::format(eval_path.display(), err.to_string()))?;
    std::fs::write(&eval_path, text + "\n")
        .map_err(|err| SimError::io(eval_path.display(), &err))?;
    let segments = report.segments.as_ref().map_or(0, Vec::len);
    let b = &e.boundaries.at_0_1s;
    let f1 = b.f1.map_or("-".to_string(), |f| format!("{f:.2}"));
    out!("kinogram demo: wrote {}/", out.display());
    out!(
        "  clip.y4m     synthetic arm-raise + squat, {} frames at {} fps",
        report.input.frames,
        report.input.fps
    );
    out!(
        "  truth.json   its exact joints and {} sub-action boundaries",
        e.boundaries.n_true
    );
    out!("  mask.y4m     the person's mask");
    out!("  report.json  what the pipeline found: {segments} sub-actions");
    out!(
        "  eval.json    scored against the truth: boundary F1 {f1} at 0.1 s (even spacing {:.2})",
        b.chance_f1
    );
    out!(
        "  card-NN.png  one card per sub-action, overview.png with arrows from the tracked body parts"
    );
    Ok(())
}
