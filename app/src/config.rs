//! Board configuration: one TOML file per board under `board-configs/`, read
//! with unknown fields rejected and validated once into a [`BoardConfig`].

use std::path::Path;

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
    #[error("{path}: {message}")]
    Parse {
        /// The file.
        path: String,
        /// The parser's message.
        message: String,
    },
    /// A value is out of range.
    #[error("{path}: {field}: {message}")]
    Invalid {
        /// The file.
        path: String,
        /// The offending field.
        field: &'static str,
        /// What is wrong with it.
        message: String,
    },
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

/// The e-ink panel.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DisplayConfig {
    /// Panel width in pixels.
    pub width: u32,
    /// Panel height in pixels.
    pub height: u32,
}

/// The thermal printer, if the board has one.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PrinterConfig {
    /// Printable width in dots.
    pub width_dots: u32,
}

/// Button timing, in milliseconds.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ButtonConfig {
    /// A press held at least this long is a long press.
    pub long_press_ms: u32,
    /// Two short presses closer than this are a double press.
    pub double_press_ms: u32,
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
    /// Button timing.
    pub button: ButtonConfig,
}

/// Smallest budget we accept: below this not even a short clip fits.
pub const MIN_BUDGET_BYTES: u64 = 4 << 20;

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
        let cfg: BoardConfig = toml::from_str(text).map_err(|e| ConfigError::Parse {
            path: path.to_string(),
            message: e.message().to_string(),
        })?;
        cfg.validate(path)?;
        Ok(cfg)
    }

    fn validate(&self, path: &str) -> Result<(), ConfigError> {
        let bad = |field, message: &str| {
            Err(ConfigError::Invalid {
                path: path.to_string(),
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
        if c.width == 0
            || c.height == 0
            || !c.width.is_multiple_of(2)
            || !c.height.is_multiple_of(2)
        {
            return bad("camera", "width and height must be even and non-zero");
        }
        if c.fps == 0 || c.fps > 120 {
            return bad("camera.fps", "must be 1..=120");
        }
        if self.working.max_width < 32 || self.working.max_height < 32 {
            return bad("working", "max_width and max_height must be at least 32");
        }
        if self.display.width == 0 || self.display.height == 0 {
            return bad("display", "width and height must be non-zero");
        }
        if let Some(p) = &self.printer {
            if p.width_dots == 0 || !p.width_dots.is_multiple_of(8) {
                return bad("printer.width_dots", "must be a non-zero multiple of 8");
            }
        }
        if self.button.long_press_ms == 0 || self.button.double_press_ms == 0 {
            return bad("button", "times must be non-zero");
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SIM: &str = include_str!("../../board-configs/sim.toml");

    #[test]
    fn every_board_config_loads() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../board-configs");
        let mut n = 0;
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "toml") {
                BoardConfig::load(&path).unwrap_or_else(|e| panic!("{e}"));
                n += 1;
            }
        }
        assert!(n >= 1);
    }

    #[test]
    fn rejects_unknown_fields_and_bad_values() {
        let e = BoardConfig::parse(&format!("{SIM}\nbogus = 1\n"), "x.toml").unwrap_err();
        assert!(
            e.to_string().starts_with("x.toml: unknown field `bogus`"),
            "{e}"
        );
        let odd = SIM.replace("width = 320", "width = 321");
        let e = BoardConfig::parse(&odd, "x.toml").unwrap_err();
        assert!(e.to_string().contains("camera"), "{e}");
    }
}
