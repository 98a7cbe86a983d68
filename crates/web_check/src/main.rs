//! The demo's web build, served and checked in a real browser.
//!
//! - `web_check serve DIR [--port PORT]` serves the folder `web/build.sh` wrote on
//!   `http://127.0.0.1:PORT/` (8080 by default).
//! - `web_check test DIR [--screenshot PATH] [--timeout SECONDS]` serves it on a free
//!   port, opens it in headless Chromium (Debian's `chromium`, or `$CHROMIUM`) on
//!   SwiftShader's WebGL2, and drives the browser over the DevTools protocol: it waits
//!   until the page's title (written by the demo every frame) says the right arm's IK
//!   converged within 1 mm after at least `MIN_FRAMES` frames, takes a screenshot and
//!   checks that the robot is drawn in it; then it clicks the white sphere, drags it by
//!   its gizmo's X arrow with the mouse, and waits until the title says the sphere moved
//!   along X and the arm reached it again; it clicks the Kinematics window's "Inspect"
//!   button and waits until the inspector is open; last it scrolls the Kinematics window
//!   down to the terrain's switch, clicks it, and waits until the terrain is on and both
//!   legs' IK converged on it. Exits with an error saying what failed.

mod browser;
mod picture;
mod serve;

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

/// Frames the scene runs before its IK state counts.
const MIN_FRAMES: u32 = 120;
/// The IK's tolerance in the demo, metres.
const TOLERANCE: f32 = 1e-3;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let value = |name: &str| {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + 1))
            .cloned()
    };
    let (Some(command), Some(dir)) = (args.first(), args.get(1)) else {
        eprintln!(
            "usage: web_check serve DIR [--port PORT] | web_check test DIR [--screenshot PATH] [--timeout SECONDS]"
        );
        return ExitCode::FAILURE;
    };
    let dir = PathBuf::from(dir);
    if !dir.join("index.html").is_file() {
        eprintln!(
            "{}: no index.html (build it first: web/build.sh)",
            dir.display()
        );
        return ExitCode::FAILURE;
    }
    let result = match command.as_str() {
        "serve" => {
            let port = value("--port").and_then(|p| p.parse().ok()).unwrap_or(8080);
            serve::serve(&dir, port)
        }
        "test" => {
            let timeout = value("--timeout")
                .and_then(|t| t.parse().ok())
                .unwrap_or(300);
            test(
                &dir,
                value("--screenshot").map(PathBuf::from),
                Duration::from_secs(timeout),
            )
        }
        other => Err(format!("unknown command {other}")),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("web_check: {error}");
            ExitCode::FAILURE
        }
    }
}

/// What the page's title says: `scene1 | frame 240 | right arm Converged 0.00003 m |
/// sphere -0.2760 0.9300 0.2200 at 560 347 x 0.99 -0.05 | terrain off at 40 690 | legs
/// Disabled Disabled | inspector closed | inspect at 160 250 | window 10 36 330 710`
/// (the sphere's part when it is in view, a widget's place when it is visible).
#[derive(Debug, PartialEq, Default)]
struct PageState {
    frame: u32,
    state: String,
    error: f32,
    sphere: Option<Sphere>,
    terrain: bool,
    /// Where the terrain's switch is.
    terrain_switch: Option<[f32; 2]>,
    /// Each leg's IK state.
    legs: Vec<String>,
    inspector_open: bool,
    /// Where the "Inspect" button is.
    inspect: Option<[f32; 2]>,
    /// The Kinematics window: its top left and bottom right corners.
    window: Option<[f32; 4]>,
}

/// Where the white sphere is: in the world, on the screen, and which way its gizmo's X
/// arrow points on the screen.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Sphere {
    position: [f32; 3],
    screen: [f32; 2],
    x_arrow: [f32; 2],
}

impl PageState {
    fn parse(title: &str) -> Option<Self> {
        let mut parts = title.split(" | ");
        if parts.next()? != "scene1" {
            return None;
        }
        let frame = parts.next()?.strip_prefix("frame ")?.parse().ok()?;
        let arm = parts.next()?.strip_prefix("right arm ")?;
        let mut words = arm.split(' ');
        let state = words.next()?.to_owned();
        let error = words.next()?.parse().ok()?;
        if words.next()? != "m" {
            return None;
        }
        let mut page = Self {
            frame,
            state,
            error,
            ..Self::default()
        };
        for part in parts {
            let (name, rest) = part.split_once(' ').unwrap_or((part, ""));
            match name {
                "sphere" => page.sphere = Sphere::parse(part),
                "terrain" => {
                    let (state, at) = rest.split_once(' ').unwrap_or((rest, ""));
                    page.terrain = state == "on";
                    page.terrain_switch = spot(at);
                }
                "legs" => page.legs = rest.split_whitespace().map(str::to_owned).collect(),
                "inspector" => page.inspector_open = rest == "open",
                "inspect" => page.inspect = spot(rest),
                "window" => {
                    let corners = numbers(rest)?;
                    page.window = Some(corners.try_into().ok()?);
                }
                _ => {}
            }
        }
        Some(page)
    }

    fn solved(&self) -> bool {
        self.state == "Converged" && self.error <= TOLERANCE
    }
}

/// `at X Y`.
fn spot(words: &str) -> Option<[f32; 2]> {
    numbers(words.strip_prefix("at ")?)?.try_into().ok()
}

/// The numbers in `words`, separated by spaces.
fn numbers(words: &str) -> Option<Vec<f32>> {
    words.split(' ').map(|word| word.parse().ok()).collect()
}

impl Sphere {
    /// `sphere X Y Z at SX SY x AX AY`.
    fn parse(part: &str) -> Option<Self> {
        let words: Vec<&str> = part.split(' ').collect();
        let ["sphere", x, y, z, "at", sx, sy, "x", ax, ay] = words[..] else {
            return None;
        };
        let number = |word: &str| word.parse::<f32>().ok();
        Some(Self {
            position: [number(x)?, number(y)?, number(z)?],
            screen: [number(sx)?, number(sy)?],
            x_arrow: [number(ax)?, number(ay)?],
        })
    }
}

/// The page, as the test drives it.
struct Page<'a> {
    browser: &'a mut browser::Browser,
    session: String,
    title: String,
}

impl Page<'_> {
    /// Waits for the first title from frame `after` on that `done` accepts.
    fn wait(
        &mut self,
        after: u32,
        timeout: Duration,
        what: &str,
        done: impl Fn(&PageState) -> bool,
    ) -> Result<PageState, String> {
        let start = Instant::now();
        loop {
            if start.elapsed() > timeout {
                return Err(format!(
                    "{what}: not seen in {} s; the page's title: {:?}",
                    timeout.as_secs(),
                    self.title
                ));
            }
            std::thread::sleep(Duration::from_millis(50));
            self.title = self.browser.evaluate(&self.session, "document.title")?;
            if self.title.contains("failed") {
                return Err(format!("the page failed: {}", self.title));
            }
            if let Some(state) = PageState::parse(&self.title)
                && state.frame >= after
                && done(&state)
            {
                return Ok(state);
            }
        }
    }

    /// A click on a widget of egui's at `at`: the pointer moved there (and two frames
    /// to hover), then the button pressed and released at once. egui counts a press
    /// held longer than 0.8 s as no click, and on SwiftShader two frames take longer.
    fn click(&mut self, at: [f32; 2]) -> Result<(), String> {
        self.mouse("mouseMoved", at, false)?;
        self.browser
            .mouse(&self.session, "mousePressed", at, "left", 1)?;
        self.mouse("mouseReleased", at, false)
    }

    /// The page's frame now.
    fn frame(&mut self) -> Result<u32, String> {
        self.title = self.browser.evaluate(&self.session, "document.title")?;
        Ok(PageState::parse(&self.title).map_or(0, |state| state.frame))
    }

    /// The mouse at `at` (with the left button held when `held`), or the button
    /// pressed or released there.
    fn mouse(&mut self, kind: &str, at: [f32; 2], held: bool) -> Result<(), String> {
        let button = if kind == "mouseMoved" && !held {
            "none"
        } else {
            "left"
        };
        let before = self.frame()?;
        self.browser
            .mouse(&self.session, kind, at, button, u32::from(held))?;
        // Two of the page's frames between events (about two a second on SwiftShader),
        // so that picking and the gizmo see each position.
        self.wait(before + 2, Duration::from_secs(30), "two frames", |_| true)?;
        Ok(())
    }
}

fn test(
    dir: &std::path::Path,
    screenshot: Option<PathBuf>,
    timeout: Duration,
) -> Result<(), String> {
    let port = serve::spawn(dir)?;
    let url = format!("http://127.0.0.1:{port}/index.html");
    let mut browser = browser::Browser::launch()?;
    let session = browser.open(&url)?;
    let mut page = Page {
        browser: &mut browser,
        session,
        title: String::new(),
    };
    let start = Instant::now();
    let solved = page.wait(MIN_FRAMES, timeout, "the right arm converged", |state| {
        state.solved() && state.sphere.is_some()
    })?;
    println!(
        "the page ran {} frames in {:.1} s: right arm {} at {:.5} m",
        solved.frame,
        start.elapsed().as_secs_f32(),
        solved.state,
        solved.error
    );
    let png = page.browser.screenshot(&page.session)?;
    if let Some(path) = &screenshot {
        std::fs::write(path, &png).map_err(|e| format!("{}: {e}", path.display()))?;
        println!("screenshot: {}", path.display());
    }
    println!("{}", picture::robot_drawn(&png)?);

    // A click on the sphere gives it the gizmo; its X arrow, grabbed 60 pixels from the
    // centre, drags it 60 pixels along. (Not nearer: the gizmo's XZ plane handle sits
    // half its size, about 37 pixels, along X, and the Z axis points almost at the
    // camera, so a grab at 35 pixels sometimes took the plane and dragged along Z too.)
    let sphere = solved.sphere.ok_or("no sphere")?;
    page.mouse("mouseMoved", sphere.screen, false)?;
    page.mouse("mousePressed", sphere.screen, true)?;
    page.mouse("mouseReleased", sphere.screen, false)?;
    let along = |pixels: f32| {
        [
            sphere.screen[0] + pixels * sphere.x_arrow[0],
            sphere.screen[1] + pixels * sphere.x_arrow[1],
        ]
    };
    page.mouse("mouseMoved", along(60.0), false)?;
    page.mouse("mousePressed", along(60.0), true)?;
    for step in 1..=6 {
        page.mouse("mouseMoved", along(60.0 + 10.0 * step as f32), true)?;
    }
    page.mouse("mouseReleased", along(120.0), false)?;
    let grabbed = page.frame()?;
    let moved = |state: &PageState| {
        state.sphere.is_some_and(|now| {
            let d = |i: usize| now.position[i] - sphere.position[i];
            // Along X only (the arrow's axis), by some centimetres.
            d(0) > 0.02 && d(1).abs() < 1e-3 && d(2).abs() < 1e-3
        })
    };
    let what = format!(
        "the sphere, at {:?} when grabbed, dragged along X and reached",
        sphere.position
    );
    let dragged = page.wait(grabbed + 1, Duration::from_secs(60), &what, |state| {
        moved(state) && state.solved()
    })?;
    let now = dragged.sphere.ok_or("no sphere")?;
    println!(
        "the gizmo dragged the sphere {:.3} m along X ({:?} to {:?}); frame {}: right arm {} at {:.5} m",
        now.position[0] - sphere.position[0],
        sphere.position,
        now.position,
        dragged.frame,
        dragged.state,
        dragged.error
    );

    // The Kinematics window's "Inspect" opens the inspector on the right arm's solver.
    let inspect = dragged.inspect.ok_or("the Inspect button is not visible")?;
    page.click(inspect)?;
    let clicked = page.frame()?;
    let opened = page.wait(
        clicked,
        Duration::from_secs(60),
        "the inspector open",
        |state| state.inspector_open,
    )?;
    println!(
        "Inspect at {inspect:?} opened the inspector (frame {})",
        opened.frame
    );

    // The terrain's switch is below the window's fold: the mouse wheel over the window
    // scrolls it into view, then a click turns the terrain on and the legs ground the
    // feet on it.
    let window = opened.window.ok_or("the Kinematics window is not shown")?;
    let inside = [(window[0] + window[2]) / 2.0, (window[1] + window[3]) / 2.0];
    page.mouse("mouseMoved", inside, false)?;
    let mut switch = opened.terrain_switch;
    for _ in 0..10 {
        if switch.is_some() {
            break;
        }
        page.browser.wheel(&page.session, inside, 200.0)?;
        let now = page.frame()?;
        switch = page
            .wait(now + 2, Duration::from_secs(30), "two frames", |_| true)?
            .terrain_switch;
    }
    let mut switch = switch.ok_or("the terrain's switch did not scroll into view")?;
    // egui scrolls smoothly over several frames, and a frame takes up to a second here:
    // the switch is clicked where it has come to rest, and clicked again where it is now
    // if the terrain has not turned on a few frames later.
    let mut clicked = page.frame()?;
    let mut clicks = 0;
    for _ in 0..4 {
        let now = page.frame()?;
        let later = page.wait(now + 2, Duration::from_secs(30), "two frames", |_| true)?;
        if later.terrain {
            break;
        }
        match later.terrain_switch {
            Some(rest) if rest == switch => {
                page.click(switch)?;
                clicks += 1;
                clicked = page.frame()?;
                let seen =
                    page.wait(clicked + 4, Duration::from_secs(60), "four frames", |_| {
                        true
                    })?;
                if seen.terrain {
                    break;
                }
                switch = seen.terrain_switch.unwrap_or(switch);
            }
            Some(moved) => switch = moved,
            None => return Err("the terrain's switch scrolled out of view".into()),
        }
    }
    let grounded = page.wait(
        clicked,
        Duration::from_secs(120),
        "the terrain on and both legs converged",
        |state| {
            state.terrain && state.legs.len() == 2 && state.legs.iter().all(|s| s == "Converged")
        },
    )?;
    println!(
        "the terrain switch at {switch:?} turned the terrain on ({clicks} click(s)); frame {}: legs {}",
        grounded.frame,
        grounded.legs.join(", ")
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::{PageState, Sphere};

    #[test]
    fn the_title_is_read_as_the_demo_writes_it() {
        let title = "scene1 | frame 240 | right arm Converged 0.00003 m | sphere -0.2760 0.9300 0.2200 at 560 347 x 0.99 -0.05 | terrain off at 40 690 | legs Disabled Disabled | inspector closed | inspect at 160 250 | window 10 36 330 710";
        let state = PageState::parse(title).unwrap();
        assert_eq!(
            state,
            PageState {
                frame: 240,
                state: "Converged".into(),
                error: 0.00003,
                sphere: Some(Sphere {
                    position: [-0.276, 0.93, 0.22],
                    screen: [560.0, 347.0],
                    x_arrow: [0.99, -0.05],
                }),
                terrain: false,
                terrain_switch: Some([40.0, 690.0]),
                legs: vec!["Disabled".into(), "Disabled".into()],
                inspector_open: false,
                inspect: Some([160.0, 250.0]),
                window: Some([10.0, 36.0, 330.0, 710.0]),
            }
        );
        assert!(state.solved());
        let far = PageState::parse(
            "scene1 | frame 300 | right arm Moving 0.01200 m | terrain on | legs Converged Converged | inspector open | inspect",
        )
        .unwrap();
        assert!(!far.solved() && far.sphere.is_none());
        assert!(far.terrain && far.inspector_open);
        assert_eq!(
            (far.terrain_switch, far.inspect, far.window),
            (None, None, None)
        );
        assert_eq!(far.legs, ["Converged", "Converged"]);
        for other in [
            "scene1 | loading",
            "scene1 | frame 30 | right arm missing",
            "",
        ] {
            assert_eq!(PageState::parse(other), None, "{other}");
        }
    }
}
