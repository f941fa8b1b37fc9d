//! `PngDisplay`: vector screens rasterised onto a white frame, rasters used
//! as they are, one grey PNG per show with the four exact levels, and write
//! errors that name the file.

// Test helpers outside #[test] functions may unwrap too.
#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};

use kinogram_hal::{CardDisplay, Cmd, EinkFrame, ErrorKind, Gray, Screen, Size, VectorList};
use kinogram_sim::display::pattern::{from_pattern, to_pattern};
use kinogram_sim::display::{draw_vector, PngDisplay};

fn folder(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("devices_display")
        .join(name);
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// The PNG as rows of 8-bit grey values.
fn read_png(path: &Path) -> (u32, u32, Vec<u8>) {
    let img = image::open(path).unwrap();
    assert_eq!(img.color(), image::ColorType::L8, "{}", path.display());
    let g = img.into_luma8();
    (g.width(), g.height(), g.into_raw())
}

#[test]
fn vector_screen_is_drawn_on_white_and_written() {
    let dir = folder("vector");
    let size = Size {
        width: 8,
        height: 5,
    };
    let mut d = PngDisplay::new(size, &dir);
    assert_eq!(d.size(), size);
    assert!(d.last().is_none());
    let mut list = VectorList::new();
    list.push(Cmd::Rect {
        origin: (0, 0),
        size: (8, 5),
        color: Gray::BLACK,
        fill: false,
    })
    .push(Cmd::Line {
        from: (1, 2),
        to: (6, 2),
        width: 1,
        color: Gray::DARK,
    })
    .push(Cmd::Rect {
        origin: (5, 1),
        size: (2, 1),
        color: Gray::LIGHT,
        fill: true,
    });
    d.show(&Screen::Vector(list)).unwrap();
    let expect = [
        "########", //
        "#    ..#", "#++++++#", "#      #", "########",
    ];
    assert_eq!(to_pattern(d.last().unwrap()), expect);
    let (w, h, px) = read_png(&dir.join("screen-001.png"));
    assert_eq!((w, h), (8, 5));
    let from_png: Vec<String> = px
        .chunks(8)
        .map(|row| {
            row.iter()
                .map(|&v| match v {
                    0 => '#',
                    85 => '+',
                    170 => '.',
                    255 => ' ',
                    other => panic!("level {other} is not one of the four"),
                })
                .collect()
        })
        .collect();
    assert_eq!(from_png, expect);
}

#[test]
fn raster_screen_is_used_as_is_and_files_are_numbered() {
    let dir = folder("raster");
    let rows = ["# +.", ".+ #", "####"];
    let frame = from_pattern(&rows);
    let mut d = PngDisplay::new(frame.dims(), &dir);
    // A dirty earlier screen must not leak into a later vector screen.
    d.show(&Screen::Raster(frame.clone())).unwrap();
    assert_eq!(d.last(), Some(&frame));
    d.show(&Screen::Vector(VectorList::new())).unwrap();
    assert_eq!(to_pattern(d.last().unwrap()), ["    "; 3]);
    d.show(&Screen::Raster(frame)).unwrap();
    assert_eq!(d.shown(), 3);
    for n in 1..=3 {
        assert!(dir.join(format!("screen-{n:03}.png")).is_file());
    }
    let (_, _, px) = read_png(&dir.join("screen-001.png"));
    assert_eq!(px, [0, 255, 85, 170, 170, 85, 255, 0, 0, 0, 0, 0]);
    let (_, _, blank) = read_png(&dir.join("screen-002.png"));
    assert!(blank.iter().all(|&v| v == 255));
}

#[test]
fn raster_of_wrong_size_is_refused() {
    let dir = folder("wrong_size");
    let mut d = PngDisplay::new(
        Size {
            width: 4,
            height: 4,
        },
        &dir,
    );
    let e = d
        .show(&Screen::Raster(EinkFrame::new(Size {
            width: 3,
            height: 4,
        })))
        .unwrap_err();
    assert_eq!(
        e.to_string(),
        format!(
            "{}: raster is 3x4, the panel is 4x4",
            dir.join("screen-001.png").display()
        )
    );
    assert_eq!(d.shown(), 0);
}

#[test]
fn write_failure_names_the_file() {
    let dir = folder("blocked");
    // A folder where the PNG should go makes the write fail.
    std::fs::create_dir_all(dir.join("screen-001.png")).unwrap();
    let mut d = PngDisplay::new(
        Size {
            width: 2,
            height: 2,
        },
        &dir,
    );
    let e = d.show(&Screen::Vector(VectorList::new())).unwrap_err();
    let text = e.to_string();
    assert!(
        text.starts_with(&format!(
            "{}: cannot write",
            dir.join("screen-001.png").display()
        )),
        "{text}"
    );
    assert!(!text.contains('\n'));
    assert_eq!(d.shown(), 0);
    assert!(d.last().is_none());
    // Once the way is clear, numbering resumes at 1; a later failure keeps
    // the last good frame.
    std::fs::remove_dir(dir.join("screen-001.png")).unwrap();
    let mut black = VectorList::new();
    black.push(Cmd::Clear(Gray::BLACK));
    d.show(&Screen::Vector(black)).unwrap();
    assert!(dir.join("screen-001.png").is_file());
    std::fs::create_dir_all(dir.join("screen-002.png")).unwrap();
    d.show(&Screen::Vector(VectorList::new())).unwrap_err();
    assert_eq!(d.shown(), 1);
    assert_eq!(to_pattern(d.last().unwrap()), ["##"; 2]);

    // A file where the folder should be.
    let file = folder("not_a_dir");
    std::fs::create_dir_all(file.parent().unwrap()).unwrap();
    std::fs::write(&file, b"x").unwrap();
    let mut d = PngDisplay::new(
        Size {
            width: 2,
            height: 2,
        },
        &file,
    );
    let e = d.show(&Screen::Vector(VectorList::new())).unwrap_err();
    assert!(
        e.to_string()
            .starts_with(&format!("{}: cannot create folder", file.display())),
        "{e}"
    );
    assert_ne!(e.kind, ErrorKind::Format);
}

#[test]
fn draw_vector_paints_over_existing_content_in_order() {
    let mut f = from_pattern(&["....", "....", "...."]);
    let mut list = VectorList::new();
    list.push(Cmd::Line {
        from: (0, 1),
        to: (3, 1),
        width: 1,
        color: Gray::BLACK,
    })
    .push(Cmd::Circle {
        center: (1, 1),
        radius: 0,
        color: Gray::WHITE,
        fill: true,
    })
    // Off-panel parts are clipped.
    .push(Cmd::Rect {
        origin: (3, -5),
        size: (10, 6),
        color: Gray::DARK,
        fill: true,
    });
    draw_vector(&list, &mut f);
    assert_eq!(to_pattern(&f), ["...+", "# ##", "...."]);
    let mut clear = VectorList::new();
    clear.push(Cmd::Clear(Gray::BLACK));
    draw_vector(&clear, &mut f);
    assert_eq!(to_pattern(&f), ["####"; 3]);
}

#[test]
fn text_is_drawn_inside_the_panel() {
    let dir = folder("text");
    let mut d = PngDisplay::new(
        Size {
            width: 64,
            height: 24,
        },
        &dir,
    );
    let mut list = VectorList::new();
    list.push(Cmd::Text {
        origin: (2, 2),
        text: "Kinogram".into(),
        size: 1,
        color: Gray::BLACK,
    });
    d.show(&Screen::Vector(list)).unwrap();
    let f = d.last().unwrap();
    let black = (0..24)
        .flat_map(|y| (0..64).map(move |x| (x, y)))
        .filter(|&(x, y)| f.get(x, y) == Some(Gray::BLACK))
        .count();
    assert!(black > 40, "{black} black pixels");
    // Nothing above the text's top-left corner.
    assert!((0..64).all(|x| f.get(x, 0) == Some(Gray::WHITE) && f.get(x, 1) == Some(Gray::WHITE)));
}
