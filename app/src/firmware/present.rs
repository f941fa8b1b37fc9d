//! The appliance's [`Presenter`]: status screens and movement cards from the
//! depiction stage (§2.3, [`crate::pipeline::depict`]) through the shared
//! layout ([`crate::render`]), so the panel, the archive's PNGs and the
//! printer show one design.
//!
//! A panel that draws primitives itself (the Waveshare UART module: the
//! board config names a serial port for it) gets the vector rendering; any
//! other panel a dithered 4-grey raster of its own size.
//!
//! With physio numbers, there is one card per movement
//! ([`depict_movements`]) and the session's summary card
//! ([`summarize_session`], with the changes since the earlier session the
//! firmware found) after them, archived as `summary.png`.

use kinogram_hal::display::{Screen, Size};

use super::compare::earlier_view;
use super::{CardOutput, Presenter, SessionView, Status};
use crate::pipeline::depict::{
    depict, depict_movements, DepictInput, DepictParams, StatusKind, StatusScreen,
};
use crate::pipeline::session::summarize_session;
use crate::render::layout::layout;
use crate::render::{dither, raster, vector, Profile, Sheet};

/// Cards and status screens for one board.
#[derive(Debug, Clone)]
pub struct CardPresenter {
    vector_panel: bool,
    params: DepictParams,
}

impl CardPresenter {
    /// A presenter for a panel that draws primitives (`vector_panel`) or
    /// takes rasters.
    pub fn new(vector_panel: bool) -> Self {
        Self {
            vector_panel,
            params: DepictParams::default(),
        }
    }

    fn panel_profile(&self, size: Size) -> Profile {
        if self.vector_panel {
            Profile::vector()
        } else {
            Profile::eink(size.width, size.height)
        }
    }

    fn screen(&self, sheet: Sheet<'_>, size: Size, view: Option<&SessionView<'_>>) -> Screen {
        let thumbs = view.map(|v| v.recorder.thumbs());
        let scene = layout(sheet, &self.panel_profile(size), thumbs);
        if self.vector_panel {
            return Screen::Vector(vector::to_vector(&scene));
        }
        match dither::eink_frame(&scene, thumbs, false) {
            Ok(f) => Screen::Raster(f),
            // A raster that cannot be made (a zero-sized panel) falls back
            // to primitives, which every display takes.
            Err(_) => Screen::Vector(vector::to_vector(&scene)),
        }
    }
}

impl Presenter for CardPresenter {
    fn status(&mut self, status: &Status, size: Size) -> Screen {
        let kind = match status {
            Status::Ready { .. } => StatusKind::Ready,
            Status::Recording { elapsed_s, max_s } => StatusKind::Recording {
                elapsed_ds: u32::try_from(elapsed_s * 10).unwrap_or(u32::MAX),
                limit_s: u32::try_from(*max_s).unwrap_or(u32::MAX),
            },
            Status::Processing { frames } => StatusKind::Processing {
                step: format!("{frames} frames: finding the movements"),
                percent: 50,
            },
            Status::Message { title, detail } => StatusKind::Error(format!("{title}: {detail}")),
        };
        let mut s = StatusScreen::new(kind);
        if let Status::Ready {
            max_recording_s,
            patient,
            framing,
            note,
        } = status
        {
            s.lines.push(format!("records up to {max_recording_s} s"));
            if let Some(p) = patient {
                s.lines.push(format!("patient {p}"));
            }
            s.lines.extend(framing.iter().cloned());
            s.lines.extend(note.iter().cloned());
        }
        self.screen(Sheet::Status(&s), size, None)
    }

    fn cards(&mut self, v: &SessionView<'_>) -> Vec<CardOutput> {
        let rec = v.recorder;
        let empty = Vec::new();
        let segments = v.summary.segments.as_ref().unwrap_or(&empty);
        let input = DepictInput {
            frames: rec.frames(),
            working: rec.working_size(),
            fps_milli: rec.input().fps.millis(),
            segments,
            tracks: v.summary.parts.as_deref().unwrap_or(&[]),
            points: v
                .summary
                .points
                .as_ref()
                .map(|p| p as &dyn crate::pipeline::depict::PartPoints),
            motion: Some(rec.store()),
            thumbs: Some(rec.thumbs()),
            time: v.time,
            curve: v.summary.segmentation_curve.as_deref(),
        };
        let thumbs = Some(rec.thumbs());
        let params = DepictParams {
            second_person: rec.second_person_seen(),
            ..self.params
        };
        let cards = match &v.summary.physio {
            Some(p) => depict_movements(&input, &params, p),
            None => depict(&input, &params),
        };
        let summary = v.summary.physio.as_ref().map(|p| {
            let earlier = v.earlier.map(|e| earlier_view(p, e));
            summarize_session(
                p,
                rec.frames(),
                rec.input().fps.millis(),
                v.time,
                v.report.patient.as_deref().or(v.patient),
                earlier.as_ref(),
            )
        });
        let mut sheets: Vec<(Sheet<'_>, Option<Vec<usize>>)> = cards
            .iter()
            .map(|c| (Sheet::Card(c), Some(c.segments.clone())))
            .collect();
        if let Some(s) = &summary {
            sheets.push((Sheet::Summary(s), Some(Vec::new())));
        }
        sheets
            .into_iter()
            .enumerate()
            .map(|(i, (sheet, segments))| {
                let png = raster::to_png(&layout(sheet, &Profile::png(), thumbs), thumbs)
                    .unwrap_or_default();
                let print = v.printer_width.and_then(|w| {
                    let scene = layout(sheet, &Profile::print(w), thumbs);
                    dither::print_raster(&scene, thumbs).ok()
                });
                let file = if matches!(sheet, Sheet::Summary(_)) {
                    "summary.png".to_string()
                } else {
                    format!("card-{:02}.png", i + 1)
                };
                CardOutput {
                    file,
                    screen: self.screen(sheet, v.display, Some(v)),
                    png,
                    print,
                    segments,
                }
            })
            .collect()
    }
}
