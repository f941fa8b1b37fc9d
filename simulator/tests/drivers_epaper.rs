//! The real `SerialEpaper` driver over a pseudo-terminal against
//! `PanelEmulator`: a typical card screen lands on the emulated glass as
//! `draw_vector` draws it (1-px tolerance for primitives, text as boxes),
//! every injected fault gives the right error kind, the next screen
//! recovers, and the mailbox runs the driver on its own thread.
//!
//! Run with `--nocapture` to see the measured bytes and times.

// Test helpers outside #[test] functions may unwrap too.
#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant};

use kinogram_hal::linux::epaper::{
    font_for, EpaperConfig, PanelPins, SerialEpaper, DEFAULT_BAUD, HEIGHT, WIDTH,
};
use kinogram_hal::mailbox::DisplayMailbox;
use kinogram_hal::{CardDisplay, Cmd, EinkFrame, Error, ErrorKind, Gray, Screen, Size, VectorList};
use kinogram_sim::display::{draw_vector, font_of};
use kinogram_sim::panel_emulator::{PanelEmulator, PanelFault, TextBox};
use serialport::TTYPort;

fn folder(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("drivers_epaper")
        .join(name);
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// Generous: an answer on a loaded machine may take a while, and a good
/// answer ends the wait at once.
fn patient() -> EpaperConfig {
    EpaperConfig {
        ack_timeout: Duration::from_secs(3),
        refresh_timeout: Duration::from_secs(5),
        ..EpaperConfig::default()
    }
}

/// Short ack timeouts for the fault tests, which must wait them out; the
/// refresh (a PNG write in the emulator) keeps a generous one.
fn impatient() -> EpaperConfig {
    EpaperConfig {
        ack_timeout: Duration::from_millis(400),
        refresh_timeout: Duration::from_secs(5),
        attempts: 2,
        quiet: Duration::from_millis(20),
    }
}

fn start(name: &str, config: EpaperConfig) -> (PanelEmulator, SerialEpaper<TTYPort>) {
    let (emu, port) = PanelEmulator::start(&folder(name)).unwrap();
    (emu, SerialEpaper::with_config(port, config))
}

const PANEL: Size = Size {
    width: WIDTH,
    height: HEIGHT,
};

/// A card-like screen: 60 lines (40 thin, 20 three pixels wide, at many
/// angles), 10 labels, 4 rectangles, 2 circles, on a light frame.
fn typical_screen() -> VectorList {
    let mut l = VectorList::new();
    l.push(Cmd::Rect {
        origin: (4, 4),
        size: (792, 592),
        color: Gray::BLACK,
        fill: false,
    })
    .push(Cmd::Rect {
        origin: (20, 20),
        size: (360, 260),
        color: Gray::LIGHT,
        fill: true,
    });
    for i in 0..60i32 {
        let a = f64::from(i) * 0.37;
        let cx = 200 + (i % 6) * 80;
        let cy = 150 + (i / 6) * 30;
        let (dx, dy) = ((a.cos() * 70.0) as i32, (a.sin() * 45.0) as i32);
        l.push(Cmd::Line {
            from: (cx - dx, cy - dy),
            to: (cx + dx, cy + dy),
            width: if i % 3 == 0 { 3 } else { 1 },
            color: if i % 2 == 0 { Gray::BLACK } else { Gray::DARK },
        });
    }
    l.push(Cmd::Rect {
        origin: (600, 420),
        size: (150, 90),
        color: Gray::DARK,
        fill: true,
    })
    .push(Cmd::Rect {
        origin: (590, 410),
        size: (170, 110),
        color: Gray::BLACK,
        fill: false,
    })
    .push(Cmd::Circle {
        center: (680, 120),
        radius: 60,
        color: Gray::BLACK,
        fill: false,
    })
    .push(Cmd::Circle {
        center: (680, 120),
        radius: 20,
        color: Gray::DARK,
        fill: true,
    });
    for i in 0..10i32 {
        l.push(Cmd::Text {
            origin: (20 + (i % 2) * 400, 440 + (i % 5) * 30),
            text: format!("rep {i} knee"),
            size: u8::try_from(i % 3).unwrap(),
            color: Gray::BLACK,
        });
    }
    l
}

fn reference(list: &VectorList) -> EinkFrame {
    let mut f = EinkFrame::new(PANEL);
    draw_vector(list, &mut f);
    f
}

fn in_box(b: &TextBox, x: u32, y: u32) -> bool {
    x >= b.x && x < b.x + b.width && y >= b.y && y < b.y + b.height
}

/// The box `draw_vector` gives a text command (its mono font's cells).
fn sim_box(cmd: &Cmd) -> Option<TextBox> {
    let Cmd::Text {
        origin, text, size, ..
    } = cmd
    else {
        return None;
    };
    let f = font_of(*size);
    let n = u32::try_from(text.chars().count()).unwrap();
    Some(TextBox {
        x: u32::try_from(origin.0).unwrap(),
        y: u32::try_from(origin.1).unwrap(),
        width: n * (f.character_size.width + f.character_spacing),
        height: f.character_size.height,
    })
}

/// The bounding box of pixels that are not `bg` inside `b`.
fn ink(frame: &EinkFrame, b: &TextBox, bg: Gray) -> Option<(u32, u32, u32, u32)> {
    let mut r: Option<(u32, u32, u32, u32)> = None;
    for y in b.y..b.y + b.height {
        for x in b.x..b.x + b.width {
            if frame.get(x, y).is_some_and(|g| g != bg) {
                r = Some(match r {
                    None => (x, y, x, y),
                    Some((a, b, c, d)) => (a.min(x), b.min(y), c.max(x), d.max(y)),
                });
            }
        }
    }
    r
}

fn has_near(f: &EinkFrame, x: u32, y: u32, g: Gray) -> bool {
    (-1i64..=1).any(|dy| {
        (-1i64..=1).any(|dx| {
            let (nx, ny) = (i64::from(x) + dx, i64::from(y) + dy);
            nx >= 0 && ny >= 0 && f.get(nx as u32, ny as u32) == Some(g)
        })
    })
}

/// Whether `(x, y)` is a pinhole in `f`: at least 5 of its 8 neighbours
/// are `g`. Both rasterisers leave a few one- or two-pixel holes where
/// thick lines cross (embedded-graphics' parallel strokes, our triangle
/// pairs); a missing or extra line never looks like that.
fn pinhole(f: &EinkFrame, x: u32, y: u32, g: Gray) -> bool {
    let mut n = 0;
    for dy in -1i64..=1 {
        for dx in -1i64..=1 {
            let (nx, ny) = (i64::from(x) + dx, i64::from(y) + dy);
            if (dx, dy) != (0, 0) && nx >= 0 && ny >= 0 && f.get(nx as u32, ny as u32) == Some(g) {
                n += 1;
            }
        }
    }
    n >= 5
}

/// Compares outside the excluded boxes: every differing pixel must have its
/// value within one pixel in the other frame. Returns (differing, unexplained).
fn compare(got: &EinkFrame, want: &EinkFrame, exclude: &[TextBox]) -> (usize, Vec<(u32, u32)>) {
    let mut differing = 0;
    let mut bad = Vec::new();
    for y in 0..HEIGHT {
        for x in 0..WIDTH {
            let (g, w) = (got.get(x, y).unwrap(), want.get(x, y).unwrap());
            if g == w || exclude.iter().any(|b| in_box(b, x, y)) {
                continue;
            }
            differing += 1;
            let shifted = has_near(want, x, y, g) && has_near(got, x, y, w);
            if !(shifted || pinhole(want, x, y, g) || pinhole(got, x, y, w)) {
                bad.push((x, y));
            }
        }
    }
    (differing, bad)
}

/// Checks the glass against `draw_vector` of `list`: primitives within one
/// pixel, each text's module cells where expected and inked inside.
fn check_glass(emu: &PanelEmulator, list: &VectorList) {
    check_glass_within(emu, list, 0, 5);
}

/// As [`check_glass`], allowing `bad_per_10k` of every 10 000 ink pixels to
/// differ by more than a pixel and `near_pct` percent within a pixel.
fn check_glass_within(emu: &PanelEmulator, list: &VectorList, bad_per_10k: usize, near_pct: usize) {
    let glass = emu.glass();
    let want = reference(list);
    let texts: Vec<&Cmd> = list
        .cmds
        .iter()
        .filter(|c| matches!(c, Cmd::Text { .. }))
        .collect();
    let boxes = emu.glass_text();
    assert_eq!(boxes.len(), texts.len());
    let mut exclude = boxes.clone();
    for (cmd, b) in texts.iter().zip(&boxes) {
        let Cmd::Text {
            origin, text, size, ..
        } = cmd
        else {
            unreachable!()
        };
        let px = font_for(*size).px();
        let n = u32::try_from(text.chars().count()).unwrap();
        assert_eq!(
            *b,
            TextBox {
                x: u32::try_from(origin.0).unwrap(),
                y: u32::try_from(origin.1).unwrap(),
                width: n * px / 2,
                height: px
            },
            "{text:?}"
        );
        let sb = sim_box(cmd).unwrap();
        exclude.push(sb);
        // Both have ink, inside their own cells, starting near the origin.
        let (gx, gy, ..) = ink(&glass, b, Gray::WHITE).expect("module text has ink");
        let (wx, wy, ..) = ink(&want, &sb, Gray::WHITE).expect("sim text has ink");
        assert!(
            gx - b.x <= px / 4 && gy - b.y <= px / 2,
            "{text:?}: {gx},{gy}"
        );
        assert!(wx - sb.x <= 4 && wy - sb.y <= 8, "{text:?}: {wx},{wy}");
    }
    let (differing, bad) = compare(&glass, &want, &exclude);
    let ink_px = (0..HEIGHT)
        .flat_map(|y| (0..WIDTH).map(move |x| (x, y)))
        .filter(|&(x, y)| want.get(x, y) != Some(Gray::WHITE))
        .count();
    println!("glass vs draw_vector: {differing} of {ink_px} ink pixels differ within 1 px");
    println!("{} pixels differ by more than 1 px", bad.len());
    assert!(
        bad.len() * 10_000 <= ink_px * bad_per_10k,
        "{} pixels differ by more than 1 px, e.g. {:?}",
        bad.len(),
        &bad[..bad.len().min(10)]
    );
    assert!(
        differing * 100 < ink_px * near_pct,
        "{differing} of {ink_px} differ"
    );
}

fn small_screen(shift: i32) -> VectorList {
    let mut l = VectorList::new();
    l.push(Cmd::Line {
        from: (10 + shift, 10),
        to: (300, 200 + shift),
        width: 1,
        color: Gray::BLACK,
    })
    .push(Cmd::Circle {
        center: (400, 300),
        radius: 30 + shift.unsigned_abs(),
        color: Gray::DARK,
        fill: true,
    });
    l
}

#[test]
fn typical_screen_matches_draw_vector_and_is_measured() {
    let (emu, mut d) = start("typical", patient());
    assert_eq!(d.size(), PANEL);
    let list = typical_screen();
    let t = Instant::now();
    d.show(&Screen::Vector(list.clone())).unwrap();
    let took = t.elapsed();
    let stats = d.last_stats();
    assert_eq!(stats.retries, 0);
    assert_eq!(stats.skipped, 0);
    assert_eq!(emu.stats().refreshes, 1);
    assert_eq!(emu.stats().rejected_bytes, 0);
    check_glass(&emu, &list);
    // The PNG holds the glass.
    let png = image::open(emu.path_of(1)).unwrap().into_luma8();
    let glass = emu.glass();
    assert_eq!((png.width(), png.height()), (WIDTH, HEIGHT));
    assert!(png
        .enumerate_pixels()
        .all(|(x, y, p)| p.0[0] == glass.get(x, y).unwrap().to_luma8()));
    let wire_ms = stats.bytes as f64 * 10.0 / f64::from(DEFAULT_BAUD) * 1000.0;
    println!(
        "typical screen ({} primitives): {} frames, {} bytes; at {} baud {:.0} ms on the wire; \
         over the pty {:.0} ms including the emulator's PNG",
        list.cmds.len(),
        stats.frames,
        stats.bytes,
        DEFAULT_BAUD,
        wire_ms,
        took.as_secs_f64() * 1000.0
    );
    assert!(emu.take_error().is_none());
}

#[test]
fn transient_faults_are_retried_within_the_screen() {
    let (emu, mut d) = start("transient", impatient());
    for fault in [
        PanelFault::NoAnswer(1),
        PanelFault::Garbage(1),
        PanelFault::DropByte,
        PanelFault::Late {
            delay: Duration::from_millis(50),
            frames: 3,
        },
    ] {
        emu.inject(fault);
        let list = small_screen(0);
        d.show(&Screen::Vector(list.clone()))
            .unwrap_or_else(|e| panic!("{fault:?}: {e}"));
        let retries = d.last_stats().retries;
        if matches!(fault, PanelFault::Late { .. }) {
            assert_eq!(
                retries, 0,
                "{fault:?}: a late answer within the timeout is fine"
            );
        } else {
            assert!(retries >= 1, "{fault:?}");
        }
        check_glass(&emu, &list);
        assert!(emu.wait_quiet(Duration::from_millis(50), Duration::from_secs(5)));
    }
    assert!(
        emu.stats().rejected_bytes > 0,
        "the dropped byte broke a frame"
    );
}

#[test]
fn persistent_faults_give_their_kind_and_the_next_screen_recovers() {
    let (emu, mut d) = start("persistent", impatient());
    let cases = [
        (PanelFault::NoAnswer(1000), ErrorKind::Timeout),
        (PanelFault::Garbage(1000), ErrorKind::Format),
        // Both tries of the handshake answered after the deadline: the
        // first answer comes after the second try's deadline too (a late
        // answer within it would be taken, see the driver's docs).
        (
            PanelFault::Late {
                delay: Duration::from_millis(1000),
                frames: 2,
            },
            ErrorKind::Timeout,
        ),
    ];
    for (i, (fault, kind)) in cases.into_iter().enumerate() {
        emu.inject(fault);
        let t = Instant::now();
        let e = d.show(&Screen::Vector(small_screen(i as i32))).unwrap_err();
        assert_eq!(e.kind(), kind, "{fault:?}: {e}");
        assert!(t.elapsed() < Duration::from_secs(3), "bounded retries");
        assert!(!e.to_string().is_empty());
        emu.clear_faults();
        assert!(emu.wait_quiet(Duration::from_millis(100), Duration::from_secs(5)));
        let list = small_screen(i as i32 + 10);
        d.show(&Screen::Vector(list.clone()))
            .unwrap_or_else(|e| panic!("after {fault:?}: {e}"));
        check_glass(&emu, &list);
    }
}

#[test]
fn driver_opens_the_tty_by_name() {
    let (emu, slave) = PanelEmulator::start(&folder("by-name")).unwrap();
    let name = emu.port_name().unwrap().to_string();
    assert!(name.starts_with("/dev/pts/"), "{name}");
    let mut d = SerialEpaper::open(&name, DEFAULT_BAUD, patient()).unwrap();
    drop(slave);
    let list = small_screen(3);
    d.show(&Screen::Vector(list.clone())).unwrap();
    check_glass(&emu, &list);
    let e = SerialEpaper::open("/dev/no-such-tty", DEFAULT_BAUD, patient()).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Disconnected, "{e}");
}

#[test]
fn closed_link_is_disconnected() {
    let (emu, mut d) = start("closed", impatient());
    d.show(&Screen::Vector(small_screen(0))).unwrap();
    drop(emu);
    let e = d.show(&Screen::Vector(small_screen(1))).unwrap_err();
    println!("closed link: {e} / {:?}", e.inner());
    assert_eq!(e.kind(), ErrorKind::Disconnected, "{e}");
}

struct EmuPins(Arc<PanelEmulator>);

impl PanelPins for EmuPins {
    fn wake(&mut self) -> std::io::Result<()> {
        self.0.wake();
        Ok(())
    }
    fn reset(&mut self) -> std::io::Result<()> {
        self.0.wake();
        Ok(())
    }
}

#[test]
fn sleeping_panel_is_woken_through_the_pins() {
    let (emu, port) = PanelEmulator::start(&folder("sleep")).unwrap();
    let emu = Arc::new(emu);
    let mut d = SerialEpaper::with_config(port, impatient());
    d.sleep().unwrap();
    // Asleep and no pins: silence.
    let mut bare = SerialEpaper::with_config(d.into_inner(), impatient());
    let e = bare.show(&Screen::Vector(small_screen(0))).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Timeout);
    let mut d = SerialEpaper::with_config(bare.into_inner(), impatient());
    d.set_pins(Box::new(EmuPins(Arc::clone(&emu))));
    let list = small_screen(2);
    d.show(&Screen::Vector(list.clone())).unwrap();
    check_glass(&emu, &list);
}

#[test]
fn mailbox_runs_the_real_driver() {
    let (emu, d) = start("mailbox", patient());
    let mb = DisplayMailbox::spawn(d).unwrap();
    assert_eq!(mb.size(), PANEL);
    let t = Instant::now();
    for i in 0..3 {
        mb.post(Screen::Vector(small_screen(i)));
    }
    assert!(t.elapsed() < Duration::from_millis(500), "post never waits");
    assert!(mb.wait_idle(Duration::from_secs(20)));
    let st = mb.status();
    assert_eq!(st.failed, 0, "{:?}", st.last_error);
    assert_eq!(st.shown + st.replaced, 3);
    assert!(st.shown >= 1);
    check_glass(&emu, &small_screen(2));
    // A raster is refused by the driver and reported through the status.
    mb.post(Screen::Raster(EinkFrame::new(PANEL)));
    assert!(mb.wait_idle(Duration::from_secs(20)));
    let e = mb.status().last_error.unwrap();
    assert_eq!(e.kind, ErrorKind::Format);
}

/// A real movement card laid out for the vector panel.
fn real_card() -> VectorList {
    use kinogram::render::{layout::layout, vector::to_vector, Profile, Sheet};
    let card = kinogram_sim::cards::sample_card(Some("2026-12-13 09:30")).unwrap();
    assert!(!card.arrows.is_empty());
    to_vector(&layout(Sheet::Card(&card), &Profile::vector(), None))
}

#[test]
fn a_real_card_reaches_the_glass() {
    let (emu, mut d) = start("real-card", patient());
    let list = real_card();
    d.show(&Screen::Vector(list.clone())).unwrap();
    assert_eq!(emu.stats().refreshes, 1);
    assert_eq!(emu.stats().rejected_bytes, 0);
    // The module and embedded-graphics draw a card's many wide arrow
    // strokes a little differently (measured on this card: 3 330 of 37 475
    // ink pixels off by one pixel, 180 by more).
    check_glass_within(&emu, &list, 60, 12);
    let stats = d.last_stats();
    println!(
        "a real card ({} primitives): {} frames, {} bytes, {:.0} ms on the wire at {} baud",
        list.cmds.len(),
        stats.frames,
        stats.bytes,
        stats.bytes as f64 * 10.0 / f64::from(DEFAULT_BAUD) * 1000.0,
        DEFAULT_BAUD
    );
    assert!(emu.take_error().is_none());
}
