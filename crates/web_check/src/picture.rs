//! Whether a screenshot of the demo shows the robot, not a blank canvas.
//!
//! The robot stands in the middle of the view at start (the Kinematics window is on the
//! left, nothing else over it): its body is light grey, well lit, and its chest has a
//! blue panel. The background (a dark blue-grey clear colour) and the floor are darker.

use std::fmt;
use std::io::Cursor;

/// The part of a 1280 by 720 view the robot stands in at start (x from, x to, y from, y
/// to), as fractions of the view.
const ROBOT: (f32, f32, f32, f32) = (0.42, 0.72, 0.08, 0.97);
/// Fractions of that part that must be the robot's grey, and pixels of its blue panel,
/// at least. Measured on the demo's first view in Chromium (SwiftShader's WebGL2): 14% of
/// the part is grey body, 4,204 pixels blue panel.
const MIN_GREY: f32 = 0.10;
const MIN_BLUE: usize = 2_000;

/// What was found in the robot's part of the view.
pub struct Robot {
    grey: f32,
    blue: usize,
    width: u32,
    height: u32,
}

impl fmt::Display for Robot {
    fn fmt(&self, f: &mut fmt::Formatter) -> fmt::Result {
        write!(
            f,
            "the robot is drawn: {:.0}% of its part of the {}x{} view is its grey body, {} pixels its blue chest panel",
            100.0 * self.grey,
            self.width,
            self.height,
            self.blue
        )
    }
}

/// Checks the PNG `png` for the robot.
pub fn robot_drawn(png: &[u8]) -> Result<Robot, String> {
    let robot = measure(png)?;
    if robot.grey < MIN_GREY || robot.blue < MIN_BLUE {
        return Err(format!(
            "no robot in the screenshot: {:.1}% grey body (at least {:.0}% wanted), {} blue panel pixels (at least {MIN_BLUE})",
            100.0 * robot.grey,
            100.0 * MIN_GREY,
            robot.blue
        ));
    }
    Ok(robot)
}

fn measure(png: &[u8]) -> Result<Robot, String> {
    let mut decoder = png::Decoder::new(Cursor::new(png));
    decoder.set_transformations(png::Transformations::EXPAND | png::Transformations::STRIP_16);
    let mut reader = decoder
        .read_info()
        .map_err(|e| format!("the screenshot: {e}"))?;
    let mut pixels = vec![0; reader.output_buffer_size().ok_or("the screenshot's size")?];
    let frame = reader
        .next_frame(&mut pixels)
        .map_err(|e| format!("the screenshot: {e}"))?;
    let channels = frame.color_type.samples();
    if channels < 3 {
        return Err("the screenshot is not in colour".into());
    }
    let (width, height) = (frame.width, frame.height);
    let span = |from: f32, to: f32, size: u32| {
        ((from * size as f32) as usize)..((to * size as f32) as usize)
    };
    let (xs, ys) = (
        span(ROBOT.0, ROBOT.1, width),
        span(ROBOT.2, ROBOT.3, height),
    );
    let (mut grey, mut blue, mut all) = (0usize, 0usize, 0usize);
    for y in ys {
        let row = &pixels[y * frame.line_size..(y + 1) * frame.line_size];
        for x in xs.clone() {
            let p = &row[x * channels..x * channels + 3];
            let (r, g, b) = (i32::from(p[0]), i32::from(p[1]), i32::from(p[2]));
            let (low, high) = (r.min(g).min(b), r.max(g).max(b));
            all += 1;
            if low > 150 && high - low < 40 {
                grey += 1;
            } else if b > 160 && b - r > 80 && b > g {
                blue += 1;
            }
        }
    }
    Ok(Robot {
        grey: grey as f32 / all.max(1) as f32,
        blue,
        width,
        height,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A `width` by `height` RGB picture coloured by `colour(x, y)`, as a PNG.
    fn png(width: u32, height: u32, colour: impl Fn(u32, u32) -> [u8; 3]) -> Vec<u8> {
        let mut bytes = Vec::new();
        let mut encoder = png::Encoder::new(&mut bytes, width, height);
        encoder.set_color(png::ColorType::Rgb);
        let mut writer = encoder.write_header().unwrap();
        let mut data = Vec::new();
        for y in 0..height {
            for x in 0..width {
                data.extend(colour(x, y));
            }
        }
        writer.write_image_data(&data).unwrap();
        drop(writer);
        bytes
    }

    #[test]
    fn a_blank_canvas_is_no_robot() {
        let blank = png(1280, 720, |_, _| [23, 26, 33]);
        assert!(robot_drawn(&blank).is_err());
        // The floor and the sky, no robot.
        let empty = png(1280, 720, |_, y| {
            if y > 400 {
                [120, 122, 128]
            } else {
                [23, 26, 33]
            }
        });
        assert!(robot_drawn(&empty).is_err());
    }

    #[test]
    fn a_grey_body_with_a_blue_panel_is_the_robot() {
        let robot = png(1280, 720, |x, y| {
            if (660..735).contains(&x) && (220..275).contains(&y) {
                [60, 130, 225]
            } else if (600..760).contains(&x) && (60..700).contains(&y) {
                [190, 195, 205]
            } else {
                [23, 26, 33]
            }
        });
        let found = robot_drawn(&robot).unwrap();
        assert!(found.blue >= 75 * 55, "{found}");
        // Without its panel it is not the robot.
        let statue = png(1280, 720, |x, y| {
            if (600..760).contains(&x) && (60..700).contains(&y) {
                [190, 195, 205]
            } else {
                [23, 26, 33]
            }
        });
        assert!(robot_drawn(&statue).is_err());
    }
}
