//! The demo's web build, served and checked in a real browser.
//!
//! - `web_check serve DIR [--port PORT]` serves the folder `web/build.sh` wrote on
//!   `http://127.0.0.1:PORT/` (8080 by default).
//! - `web_check test DIR [--screenshot PATH] [--timeout SECONDS]` serves it on a free
//!   port, opens it in headless Chromium (Debian's `chromium`, or `$CHROMIUM`) on
//!   SwiftShader's WebGL2, and drives the browser over the DevTools protocol: it waits
//!   until the page's title (written by the demo every 30 frames) says the right arm's IK
//!   converged within 1 mm after at least `MIN_FRAMES` frames, takes a screenshot, and
//!   checks that the robot is drawn in it. Exits with an error saying what failed.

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

/// What the page's title says: `scene1 | frame 240 | right arm Converged 0.00012 m`.
#[derive(Debug, PartialEq)]
struct PageState {
    frame: u32,
    state: String,
    error: f32,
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
        (words.next()? == "m").then_some(Self {
            frame,
            state,
            error,
        })
    }

    fn solved(&self) -> bool {
        self.frame >= MIN_FRAMES && self.state == "Converged" && self.error <= TOLERANCE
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
    let page = browser.open(&url)?;
    let start = Instant::now();
    let mut title = String::new();
    let state = loop {
        if start.elapsed() > timeout {
            return Err(format!(
                "no solved state after {} s; the page's title: {title:?}",
                timeout.as_secs()
            ));
        }
        std::thread::sleep(Duration::from_millis(500));
        title = browser.evaluate(&page, "document.title")?;
        if title.contains("failed") {
            return Err(format!("the page failed: {title}"));
        }
        if let Some(state) = PageState::parse(&title)
            && state.solved()
        {
            break state;
        }
    };
    println!(
        "the page ran {} frames in {:.1} s: right arm {} at {:.5} m",
        state.frame,
        start.elapsed().as_secs_f32(),
        state.state,
        state.error
    );
    let png = browser.screenshot(&page)?;
    if let Some(path) = &screenshot {
        std::fs::write(path, &png).map_err(|e| format!("{}: {e}", path.display()))?;
        println!("screenshot: {}", path.display());
    }
    let robot = picture::robot_drawn(&png)?;
    println!("{robot}");
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::PageState;

    #[test]
    fn the_title_is_read_as_the_demo_writes_it() {
        let state = PageState::parse("scene1 | frame 240 | right arm Converged 0.00012 m").unwrap();
        assert_eq!(
            state,
            PageState {
                frame: 240,
                state: "Converged".into(),
                error: 0.00012,
            }
        );
        assert!(state.solved());
        let early = PageState::parse("scene1 | frame 30 | right arm Converged 0.00012 m").unwrap();
        assert!(!early.solved());
        let far = PageState::parse("scene1 | frame 300 | right arm Moving 0.01200 m").unwrap();
        assert!(!far.solved());
        for other in [
            "scene1 | loading",
            "scene1 | frame 30 | right arm missing",
            "",
        ] {
            assert_eq!(PageState::parse(other), None, "{other}");
        }
    }
}
