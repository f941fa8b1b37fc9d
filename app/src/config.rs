//! Board configuration: one TOML file per board under `board-configs/`, read
//! with unknown fields rejected and validated once into a [`BoardConfig`].
//!
//! Fields added for the real devices (camera backend and device, GPIO
//! lines, serial ports, storage, landmark model) are all optional or
//! defaulted, so a file that names only what the simulator needs (as
//! `sim.toml` does) stays valid. A rejected file's error names the file,
//! the line and the key (`board-configs/x.toml:12: camera.fps: must be
//! 1..=120`).

use std::path::{Path, PathBuf};

use serde::Deserialize;

/// Why a board configuration was rejected.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// What the OS said.
        source: std::io::Error,
    },
    /// The file is not valid TOML for a board configuration.
    #[error("{path}:{line}: {key}{sep}{message}", line = fmt_line(*.line), sep = if key.is_empty() { "" } else { ": " })]
    Parse {
        /// The file.
        path: String,
        /// 1-based line of the offending text, if the parser gave a place.
        line: Option<usize>,
        /// The dotted key at that place (`camera.fps`), or empty.
        key: String,
        /// The parser's message.
        message: String,
    },
    /// A value is out of range.
    #[error("{path}:{line}: {field}: {message}", line = fmt_line(*.line))]
    Invalid {
        /// The file.
        path: String,
        /// 1-based line of the key, if it is written in the file.
        line: Option<usize>,
        /// The offending field.
        field: &'static str,
        /// What is wrong with it.
        message: String,
    },
}

fn fmt_line(line: Option<usize>) -> String {
    line.map_or_else(|| "?".to_string(), |l| l.to_string())
}

/// Which capture stack the camera uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum CameraBackend {
    /// A V4L2 node (USB UVC webcams), `linuxvideo`.
    #[default]
    V4l2,
    /// libcamera (CSI cameras on a Raspberry Pi 5).
    Libcamera,
    /// Files and synthetic scenes (the simulator).
    Sim,
}

/// Camera negotiation: what the board asks its camera for.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraConfig {
    /// Capture width in pixels.
    pub width: u32,
    /// Capture height in pixels.
    pub height: u32,
    /// Capture rate in frames per second.
    pub fps: u32,
    /// Capture stack.
    #[serde(default)]
    pub backend: CameraBackend,
    /// V4L2: the device node (default `/dev/video0`); libcamera: the
    /// camera's index in libcamera's list as a number (default `0`).
    #[serde(default)]
    pub device: Option<String>,
}

impl CameraConfig {
    /// The V4L2 node to open.
    pub fn v4l2_device(&self) -> &str {
        self.device.as_deref().unwrap_or("/dev/video0")
    }

    /// The libcamera camera index.
    pub fn libcamera_index(&self) -> usize {
        self.device
            .as_deref()
            .and_then(|d| d.parse().ok())
            .unwrap_or(0)
    }
}

/// The processing resolution: frames larger than this are reduced by an
/// integer factor until they fit.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorkingConfig {
    /// Largest working width in pixels.
    pub max_width: u32,
    /// Largest working height in pixels.
    pub max_height: u32,
}

/// A GPIO line: `chip` + `line` (offset), or `line_name`.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GpioLine {
    /// Chip: `gpiochip0` or a path such as `/dev/gpiochip4`.
    #[serde(default)]
    pub chip: Option<String>,
    /// Offset of the line on the chip.
    #[serde(default)]
    pub line: Option<u32>,
    /// Line name (e.g. `GPIO17` on a Raspberry Pi), instead of chip + line.
    #[serde(default)]
    pub line_name: Option<String>,
    /// The line is active when low.
    #[serde(default)]
    pub active_low: bool,
}

impl GpioLine {
    fn check(&self) -> Result<(), &'static str> {
        match (&self.chip, self.line, &self.line_name) {
            (Some(_), Some(_), None) | (None, None, Some(_)) => Ok(()),
            _ => Err("give either chip and line, or line_name"),
        }
    }
}

/// The e-ink panel.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DisplayConfig {
    /// Panel width in pixels.
    pub width: u32,
    /// Panel height in pixels.
    pub height: u32,
    /// Serial port of a UART panel (e.g. `/dev/serial0`); none on the
    /// simulator.
    #[serde(default)]
    pub port: Option<String>,
    /// Baud rate of the UART panel.
    #[serde(default = "default_panel_baud")]
    pub baud: u32,
    /// The module's WAKE_UP line.
    #[serde(default)]
    pub wake: Option<GpioLine>,
    /// The module's RESET line.
    #[serde(default)]
    pub reset: Option<GpioLine>,
}

fn default_panel_baud() -> u32 {
    115_200
}

/// Serial flow control for the printer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum FlowControl {
    /// None.
    #[default]
    None,
    /// RTS/CTS.
    Hardware,
    /// XON/XOFF.
    Xonxoff,
}

/// The thermal printer, if the board has one.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PrinterConfig {
    /// Printable width in dots.
    pub width_dots: u32,
    /// Serial port of a serial printer.
    #[serde(default)]
    pub port: Option<String>,
    /// USB printer device file (`/dev/usb/lp0`), instead of `port`.
    #[serde(default)]
    pub lp_device: Option<String>,
    /// Baud rate of a serial printer.
    #[serde(default = "default_printer_baud")]
    pub baud: u32,
    /// Flow control of a serial printer.
    #[serde(default)]
    pub flow_control: FlowControl,
    /// Ask a serial printer for its paper status before each print.
    #[serde(default)]
    pub paper_status: bool,
}

fn default_printer_baud() -> u32 {
    9600
}

/// Pull resistor of the button line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Bias {
    /// Pull up: a button to ground.
    #[default]
    PullUp,
    /// Pull down.
    PullDown,
    /// No pull.
    Disabled,
    /// As the firmware left it.
    AsIs,
}

/// The record button: its line and timing, in milliseconds.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ButtonConfig {
    /// A press held at least this long is a long press.
    pub long_press_ms: u32,
    /// Two short presses closer than this are a double press.
    pub double_press_ms: u32,
    /// GPIO chip (with `line`).
    #[serde(default)]
    pub chip: Option<String>,
    /// Line offset on `chip`.
    #[serde(default)]
    pub line: Option<u32>,
    /// Line name, instead of chip + line.
    #[serde(default)]
    pub line_name: Option<String>,
    /// Pressed when low (a button to ground with a pull-up).
    #[serde(default = "yes")]
    pub active_low: bool,
    /// Pull resistor.
    #[serde(default)]
    pub bias: Bias,
    /// Debounce period.
    #[serde(default = "default_debounce_ms")]
    pub debounce_ms: u32,
}

fn yes() -> bool {
    true
}

fn default_debounce_ms() -> u32 {
    20
}

impl ButtonConfig {
    /// The button's line, if the board wires one.
    pub fn gpio(&self) -> Option<GpioLine> {
        if self.chip.is_none() && self.line.is_none() && self.line_name.is_none() {
            return None;
        }
        Some(GpioLine {
            chip: self.chip.clone(),
            line: self.line,
            line_name: self.line_name.clone(),
            active_low: self.active_low,
        })
    }
}

/// Where recordings and cards are stored.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StorageConfig {
    /// Folder for cards and reports.
    pub folder: PathBuf,
    /// Keep the raw clip after the cards are made (off: the clip is never
    /// written, DESIGN.md "the raw clip is not kept").
    #[serde(default)]
    pub keep_raw_video: bool,
    /// Sessions older than this many days are deleted, exported or not
    /// (`kinogram::firmware::retention`); at least 1. Absent: sessions are
    /// kept until deleted by hand.
    #[serde(default)]
    pub retention_days: Option<i64>,
}

impl Default for StorageConfig {
    fn default() -> Self {
        Self {
            folder: PathBuf::from("kinogram-out"),
            keep_raw_video: false,
            retention_days: None,
        }
    }
}

/// Where the board's wall time may come from (`kinogram::firmware::clock`).
#[derive(Debug, Clone, PartialEq, Eq, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct ClockConfig {
    /// A battery-backed real-time clock whose time is trusted, by its name
    /// under `/sys/class/rtc` (`rtc0`; `/dev/rtc0` is accepted). Absent: the
    /// wall time is used only while the kernel says NTP has synchronised
    /// the clock.
    #[serde(default)]
    pub rtc: Option<String>,
}

impl ClockConfig {
    /// The RTC's sysfs name (`rtc0`), if one is named.
    pub fn rtc_name(&self) -> Option<&str> {
        self.rtc
            .as_deref()
            .map(|r| r.strip_prefix("/dev/").unwrap_or(r))
    }
}

/// Export of finished sessions to a USB stick
/// (`kinogram::firmware::export`).
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExportConfig {
    /// The `kinogram-export` folder on the stick, where the system mounts
    /// it; the folder being there starts an export.
    #[serde(default = "default_export_folder")]
    pub folder: PathBuf,
    /// This station's sub-folder in `folder`, so one stick can collect
    /// several stations (`[A-Za-z0-9_-]`). Absent: the host name.
    #[serde(default)]
    pub station: Option<String>,
}

fn default_export_folder() -> PathBuf {
    PathBuf::from("/media/kinogram/kinogram-export")
}

impl Default for ExportConfig {
    fn default() -> Self {
        Self {
            folder: default_export_folder(),
            station: None,
        }
    }
}

/// Whether `s` is a usable folder-name part: `[A-Za-z0-9_-]`, 1 to 64 long.
fn is_plain_name(s: &str) -> bool {
    (1..=64).contains(&s.len())
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
}

/// The longest retention period accepted, days (100 years).
pub const MAX_RETENTION_DAYS: i64 = 36_500;

/// Checks a retention period in days: `Ok(days)` for 1 to
/// [`MAX_RETENTION_DAYS`], otherwise what is wrong with it.
pub fn check_retention_days(days: i64) -> Result<u32, String> {
    if days < 1 {
        return Err(format!(
            "must be at least 1 day, not {days} (0 or less would delete every session)"
        ));
    }
    if days > MAX_RETENTION_DAYS {
        return Err(format!("must be at most {MAX_RETENTION_DAYS} days"));
    }
    u32::try_from(days).map_err(|_| format!("must be at most {MAX_RETENTION_DAYS} days"))
}

/// Which landmark network.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum LandmarkModel {
    /// BlazePose GHUM lite.
    #[default]
    Lite,
    /// BlazePose GHUM full.
    Full,
}

impl LandmarkModel {
    /// The vendored network this names.
    pub fn net(self) -> crate::pipeline::nn::Net {
        match self {
            Self::Lite => crate::pipeline::nn::Net::Lite,
            Self::Full => crate::pipeline::nn::Net::Full,
        }
    }

    /// Parses `lite` or `full` (a CLI's `--model`).
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "lite" => Some(Self::Lite),
            "full" => Some(Self::Full),
            _ => None,
        }
    }
}

/// The landmark network's settings.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LandmarkConfig {
    /// Model size.
    #[serde(default)]
    pub model: LandmarkModel,
    /// Run the network on every `stride`-th frame.
    #[serde(default = "one")]
    pub stride: u32,
    /// Run the part detector on a second core, overlapping the other
    /// per-frame stages, when the board has one (default `true`; ignored on
    /// a single core).
    #[serde(default = "yes")]
    pub second_core: bool,
}

fn one() -> u32 {
    1
}

impl Default for LandmarkConfig {
    fn default() -> Self {
        Self {
            model: LandmarkModel::Lite,
            stride: 1,
            second_core: true,
        }
    }
}

/// Where the camera looks at the patient from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Orientation {
    /// The patient faces the camera.
    Front,
    /// The camera sees the patient from the side.
    Side,
}

/// A board, as written in its TOML file.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoardConfig {
    /// Board name, shown in logs.
    pub name: String,
    /// Memory the whole application may use, in bytes.
    pub memory_budget_bytes: u64,
    /// Longest recording in seconds.
    pub max_recording_s: u32,
    /// Camera orientation relative to the patient.
    pub orientation: Orientation,
    /// Camera.
    pub camera: CameraConfig,
    /// Processing resolution.
    pub working: WorkingConfig,
    /// Display.
    pub display: DisplayConfig,
    /// Printer, if fitted.
    pub printer: Option<PrinterConfig>,
    /// Button.
    pub button: ButtonConfig,
    /// Status LED (on while recording), if fitted.
    #[serde(default)]
    pub led: Option<GpioLine>,
    /// Storage.
    #[serde(default)]
    pub storage: StorageConfig,
    /// Landmark network.
    #[serde(default)]
    pub landmark: LandmarkConfig,
    /// Wall clock.
    #[serde(default)]
    pub clock: ClockConfig,
    /// Export to a USB stick.
    #[serde(default)]
    pub export: ExportConfig,
}

/// Smallest budget we accept: below this not even a short clip fits.
pub const MIN_BUDGET_BYTES: u64 = 4 << 20;

/// 1-based line of byte offset `at` in `text`.
fn line_of(text: &str, at: usize) -> usize {
    text.as_bytes()[..at.min(text.len())]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
        + 1
}

/// The table header (`[camera]` → `camera`) in force at line `line`.
fn table_at(text: &str, line: usize) -> Option<String> {
    text.lines()
        .take(line)
        .filter_map(|l| {
            let t = l.trim();
            (t.starts_with('[') && !t.starts_with("[["))
                .then(|| t.trim_matches(|c| c == '[' || c == ']').trim().to_string())
        })
        .last()
}

/// The dotted key written on line `line` (`key = ...` under a table).
fn key_at(text: &str, line: usize) -> String {
    let Some(l) = text.lines().nth(line.saturating_sub(1)) else {
        return String::new();
    };
    let t = l.trim();
    if t.starts_with('[') {
        return t.trim_matches(|c| c == '[' || c == ']').trim().to_string();
    }
    let key = t.split('=').next().unwrap_or("").trim();
    match table_at(text, line) {
        Some(table) if !key.is_empty() => format!("{table}.{key}"),
        _ => key.to_string(),
    }
}

/// The line where dotted `field` (`camera.fps`, `printer`) is written.
fn line_of_key(text: &str, field: &str) -> Option<usize> {
    let (table, key) = match field.rsplit_once('.') {
        Some((t, k)) => (Some(t), k),
        None => (None, field),
    };
    let mut current: Option<String> = None;
    for (i, l) in text.lines().enumerate() {
        let t = l.trim();
        if t.starts_with('[') {
            let name = t.trim_matches(|c| c == '[' || c == ']').trim().to_string();
            if table.is_none() && name == key {
                return Some(i + 1);
            }
            current = Some(name);
            continue;
        }
        let k = t.split('=').next().unwrap_or("").trim();
        if k == key && current.as_deref() == table {
            return Some(i + 1);
        }
    }
    None
}

impl BoardConfig {
    /// Reads and validates a board file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let p = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
            path: p.clone(),
            source,
        })?;
        Self::parse(&text, &p)
    }

    /// Parses and validates board TOML; `path` names it in errors.
    pub fn parse(text: &str, path: &str) -> Result<Self, ConfigError> {
        let cfg: BoardConfig = toml::from_str(text).map_err(|e| {
            let line = e.span().map(|s| line_of(text, s.start));
            ConfigError::Parse {
                path: path.to_string(),
                line,
                key: line.map(|l| key_at(text, l)).unwrap_or_default(),
                message: e.message().trim().to_string(),
            }
        })?;
        cfg.validate(text, path)?;
        Ok(cfg)
    }

    fn validate(&self, text: &str, path: &str) -> Result<(), ConfigError> {
        let bad = |field: &'static str, message: &str| {
            Err(ConfigError::Invalid {
                path: path.to_string(),
                line: line_of_key(text, field),
                field,
                message: message.to_string(),
            })
        };
        if self.memory_budget_bytes < MIN_BUDGET_BYTES {
            return bad("memory_budget_bytes", "must be at least 4 MiB");
        }
        if self.max_recording_s == 0 || self.max_recording_s > 600 {
            return bad("max_recording_s", "must be 1..=600");
        }
        let c = &self.camera;
        if c.width == 0 || !c.width.is_multiple_of(2) {
            return bad("camera.width", "must be even and non-zero");
        }
        if c.height == 0 || !c.height.is_multiple_of(2) {
            return bad("camera.height", "must be even and non-zero");
        }
        if c.fps == 0 || c.fps > 120 {
            return bad("camera.fps", "must be 1..=120");
        }
        if c.backend == CameraBackend::Libcamera
            && c.device
                .as_deref()
                .is_some_and(|d| d.parse::<usize>().is_err())
        {
            return bad(
                "camera.device",
                "libcamera cameras are named by index (0, 1, ...)",
            );
        }
        if self.working.max_width < 32 {
            return bad("working.max_width", "must be at least 32");
        }
        if self.working.max_height < 32 {
            return bad("working.max_height", "must be at least 32");
        }
        let d = &self.display;
        if d.width == 0 {
            return bad("display.width", "must be non-zero");
        }
        if d.height == 0 {
            return bad("display.height", "must be non-zero");
        }
        if d.baud == 0 {
            return bad("display.baud", "must be non-zero");
        }
        if d.wake.as_ref().is_some_and(|l| l.check().is_err()) {
            return bad("display.wake", "give either chip and line, or line_name");
        }
        if d.reset.as_ref().is_some_and(|l| l.check().is_err()) {
            return bad("display.reset", "give either chip and line, or line_name");
        }
        if let Some(p) = &self.printer {
            if p.width_dots == 0 || !p.width_dots.is_multiple_of(8) {
                return bad("printer.width_dots", "must be a non-zero multiple of 8");
            }
            if p.port.is_some() && p.lp_device.is_some() {
                return bad(
                    "printer.lp_device",
                    "give either port or lp_device, not both",
                );
            }
            if p.baud == 0 {
                return bad("printer.baud", "must be non-zero");
            }
        }
        let b = &self.button;
        if b.long_press_ms == 0 {
            return bad("button.long_press_ms", "must be non-zero");
        }
        if b.double_press_ms == 0 {
            return bad("button.double_press_ms", "must be non-zero");
        }
        if b.debounce_ms > 1000 {
            return bad("button.debounce_ms", "must be at most 1000");
        }
        if b.debounce_ms >= b.long_press_ms {
            return bad("button.debounce_ms", "must be shorter than long_press_ms");
        }
        if b.gpio().is_some_and(|l| l.check().is_err()) {
            return bad("button.line", "give either chip and line, or line_name");
        }
        if self.led.as_ref().is_some_and(|l| l.check().is_err()) {
            return bad("led", "give either chip and line, or line_name");
        }
        if self.landmark.stride == 0 || self.landmark.stride > 30 {
            return bad("landmark.stride", "must be 1..=30");
        }
        if self.storage.folder.as_os_str().is_empty() {
            return bad("storage.folder", "must not be empty");
        }
        if let Some(days) = self.storage.retention_days {
            if let Err(m) = check_retention_days(days) {
                return bad("storage.retention_days", &m);
            }
        }
        if let Some(r) = self.clock.rtc_name() {
            if !is_plain_name(r) {
                return bad(
                    "clock.rtc",
                    "name an RTC as under /sys/class/rtc, e.g. rtc0",
                );
            }
        }
        if self.export.folder.as_os_str().is_empty() {
            return bad("export.folder", "must not be empty");
        }
        if self
            .export
            .station
            .as_deref()
            .is_some_and(|s| !is_plain_name(s))
        {
            return bad("export.station", "use 1 to 64 of A-Z a-z 0-9 - _");
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SIM: &str = include_str!("../../board-configs/sim.toml");

    fn boards() -> Vec<(PathBuf, BoardConfig)> {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../board-configs");
        let mut out = Vec::new();
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "toml") {
                let cfg = BoardConfig::load(&path).unwrap_or_else(|e| panic!("{e}"));
                out.push((path, cfg));
            }
        }
        out.sort_by(|a, b| a.0.cmp(&b.0));
        out
    }

    #[test]
    fn every_board_config_loads() {
        let all = boards();
        let names: Vec<_> = all.iter().map(|(_, c)| c.name.as_str()).collect();
        for want in ["sim", "rpi5-cm3", "rpi4-uvc", "rpi-zero2w"] {
            assert!(names.contains(&want), "{want} missing from {names:?}");
        }
        for (path, c) in &all {
            let p = path.display();
            if c.name == "sim" {
                assert_eq!(c.camera.backend, CameraBackend::Sim, "{p}");
                continue;
            }
            // Real boards name every device the firmware opens.
            assert!(c.button.gpio().is_some(), "{p}: button line");
            assert!(c.display.port.is_some(), "{p}: display port");
            assert!(c.display.wake.is_some() && c.display.reset.is_some(), "{p}");
            assert!(c.led.is_some(), "{p}: LED line");
            assert!(!c.storage.keep_raw_video, "{p}: raw video is not kept");
        }
        let zero = &all.iter().find(|(_, c)| c.name == "rpi-zero2w").unwrap().1;
        assert!(all
            .iter()
            .all(|(_, c)| c.memory_budget_bytes >= zero.memory_budget_bytes));
    }

    #[test]
    fn every_board_plans_its_longest_recording() {
        use kinogram_hal::{Fps, FrameFormat, PixelFormat};
        for (path, c) in boards() {
            let input = FrameFormat {
                width: c.camera.width,
                height: c.camera.height,
                pixel: PixelFormat::LumaRgb8,
                fps: Fps::new(c.camera.fps, 1).unwrap(),
            };
            let r = crate::recorder::Recorder::new(&c, input);
            assert!(r.is_ok(), "{}: {:?}", path.display(), r.err());
        }
    }

    #[test]
    fn sim_defaults_keep_old_behaviour() {
        let c = BoardConfig::parse(SIM, "sim.toml").unwrap();
        assert_eq!(c.storage, StorageConfig::default());
        assert_eq!(c.landmark, LandmarkConfig::default());
        assert_eq!(c.display.baud, 115_200);
        assert!(c.led.is_none());
        // A file without any of the new keys still loads.
        let old = SIM.replace("backend = \"sim\"\n", "");
        let o = BoardConfig::parse(&old, "old.toml").unwrap();
        assert_eq!(o.camera.backend, CameraBackend::V4l2);
        assert_eq!(o.camera.v4l2_device(), "/dev/video0");
        assert!(o.button.active_low && o.button.debounce_ms == 20);
    }

    #[test]
    fn errors_name_file_line_and_key() {
        let e = BoardConfig::parse(&format!("{SIM}\nbogus = 1\n"), "x.toml").unwrap_err();
        let s = e.to_string();
        let line = SIM.lines().count() + 2;
        assert!(s.starts_with(&format!("x.toml:{line}: ")), "{s}");
        assert!(s.contains("unknown field `bogus`"), "{s}");

        let bad_type = SIM.replace("fps = 25", "fps = \"fast\"");
        let s = BoardConfig::parse(&bad_type, "y.toml")
            .unwrap_err()
            .to_string();
        let line = line_of_key(SIM, "camera.fps").unwrap();
        assert!(
            s.starts_with(&format!("y.toml:{line}: camera.fps: ")),
            "{s}"
        );

        let odd = SIM.replace("width = 320", "width = 321");
        let s = BoardConfig::parse(&odd, "z.toml").unwrap_err().to_string();
        let line = line_of_key(SIM, "camera.width").unwrap();
        assert_eq!(
            s,
            format!("z.toml:{line}: camera.width: must be even and non-zero")
        );

        let unknown_in_table = SIM.replace("[button]\n", "[button]\nlong_pres_ms = 3\n");
        let s = BoardConfig::parse(&unknown_in_table, "w.toml")
            .unwrap_err()
            .to_string();
        assert!(s.contains("button.long_pres_ms"), "{s}");

        let both = format!("{SIM}\n[led]\nchip = \"gpiochip0\"\nline = 4\nline_name = \"GPIO4\"\n");
        let s = BoardConfig::parse(&both, "v.toml").unwrap_err().to_string();
        assert!(s.contains(": led: give either chip and line"), "{s}");
    }

    #[test]
    fn new_keys_have_defaults_and_bad_values_name_file_and_key() {
        let c = BoardConfig::parse(SIM, "sim.toml").unwrap();
        assert_eq!(c.storage.retention_days, None);
        assert_eq!(c.clock, ClockConfig::default());
        assert_eq!(
            c.export.folder,
            Path::new("/media/kinogram/kinogram-export")
        );
        let with = format!(
            "{SIM}\n[storage]\nfolder = \"/var/lib/kinogram\"\nretention_days = 90\n\
             [clock]\nrtc = \"/dev/rtc0\"\n[export]\nstation = \"physio-2\"\n"
        );
        let c = BoardConfig::parse(&with, "w.toml").unwrap();
        assert_eq!(c.storage.retention_days, Some(90));
        assert_eq!(c.clock.rtc_name(), Some("rtc0"));
        assert_eq!(c.export.station.as_deref(), Some("physio-2"));
        for (days, want) in [("0", "at least 1 day, not 0"), ("-3", "not -3")] {
            let text = with.replace("retention_days = 90", &format!("retention_days = {days}"));
            let s = BoardConfig::parse(&text, "b.toml").unwrap_err().to_string();
            let line = line_of_key(&text, "storage.retention_days").unwrap();
            assert!(
                s.starts_with(&format!("b.toml:{line}: storage.retention_days: must be")),
                "{s}"
            );
            assert!(s.contains(want), "{s}");
        }
        let s = BoardConfig::parse(&with.replace("= 90", "= 99999"), "b.toml")
            .unwrap_err()
            .to_string();
        assert!(
            s.contains("storage.retention_days: must be at most 36500"),
            "{s}"
        );
        let s = BoardConfig::parse(&with.replace("= 90", "= \"ninety\""), "b.toml")
            .unwrap_err()
            .to_string();
        assert!(s.contains("storage.retention_days"), "{s}");
        let s = BoardConfig::parse(&with.replace("physio-2", "a/b"), "b.toml")
            .unwrap_err()
            .to_string();
        assert!(s.contains("export.station: use 1 to 64"), "{s}");
        let s = BoardConfig::parse(&with.replace("/dev/rtc0", "../rtc"), "b.toml")
            .unwrap_err()
            .to_string();
        assert!(s.contains("clock.rtc: name an RTC"), "{s}");
    }

    #[test]
    fn a_bad_file_on_disk_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("broken.toml");
        std::fs::write(&p, SIM.replace("fps = 25", "fps = 0")).unwrap();
        let s = BoardConfig::load(&p).unwrap_err().to_string();
        assert!(s.starts_with(&p.display().to_string()), "{s}");
        assert!(s.contains("camera.fps: must be 1..=120"), "{s}");
        let missing = dir.path().join("none.toml");
        assert!(BoardConfig::load(&missing)
            .unwrap_err()
            .to_string()
            .starts_with(&missing.display().to_string()));
    }
}
