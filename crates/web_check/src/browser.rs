//! Headless Chromium driven over the DevTools protocol on a pipe
//! (`--remote-debugging-pipe`: commands in on the browser's file descriptor 3, answers
//! and events out on 4, each a JSON message ended by a NUL byte). The two descriptors are
//! named pipes the shell that starts the browser opens for it.

use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, Write};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{Receiver, RecvTimeoutError};
use std::time::Duration;

use base64::Engine;
use serde_json::{Value, json};

/// How long one command may take.
const ANSWER: Duration = Duration::from_secs(60);

/// A running headless Chromium.
pub struct Browser {
    child: Child,
    commands: File,
    messages: Receiver<Value>,
    next: u64,
    dir: PathBuf,
}

impl Browser {
    /// Starts `$CHROMIUM` (or `chromium`) headless, on SwiftShader's WebGL2.
    pub fn launch() -> Result<Self, String> {
        let chromium = std::env::var("CHROMIUM").unwrap_or_else(|_| "chromium".into());
        let dir = std::env::temp_dir().join(format!("web_check-{}", std::process::id()));
        std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        let (to_browser, from_browser) = (dir.join("to-browser"), dir.join("from-browser"));
        for fifo in [&to_browser, &from_browser] {
            let _ = std::fs::remove_file(fifo);
            let made = Command::new("mkfifo")
                .arg(fifo)
                .status()
                .map_err(|e| format!("mkfifo: {e}"))?;
            if !made.success() {
                return Err(format!("mkfifo {} failed", fifo.display()));
            }
        }
        let log = File::create(dir.join("chromium.log")).map_err(|e| e.to_string())?;
        let child = Command::new("sh")
            .arg("-c")
            .arg(r#"exec "$0" "$@" 3<"$TO_BROWSER" 4>"$FROM_BROWSER""#)
            .arg(&chromium)
            .args([
                "--headless=new",
                "--no-sandbox",
                "--use-angle=swiftshader",
                "--enable-unsafe-swiftshader",
                "--ignore-gpu-blocklist",
                "--remote-debugging-pipe",
                "--window-size=1280,807",
                "--no-first-run",
                "--no-default-browser-check",
                "--disable-background-timer-throttling",
                "--disable-renderer-backgrounding",
                "--disable-backgrounding-occluded-windows",
            ])
            .arg(format!("--user-data-dir={}", dir.join("profile").display()))
            .arg("about:blank")
            .env("TO_BROWSER", &to_browser)
            .env("FROM_BROWSER", &from_browser)
            .stdin(Stdio::null())
            .stdout(log.try_clone().map_err(|e| e.to_string())?)
            .stderr(log)
            .spawn()
            .map_err(|e| format!("{chromium}: {e} (install Debian's chromium package)"))?;
        // The shell opens the browser's end of the commands first, then of the messages:
        // opened in the same order here, neither waits for the other.
        let commands = OpenOptions::new()
            .write(true)
            .open(&to_browser)
            .map_err(|e| format!("the browser's commands: {e}"))?;
        let answers =
            File::open(&from_browser).map_err(|e| format!("the browser's answers: {e}"))?;
        let (send, messages) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            for message in BufReader::new(answers).split(0).map_while(Result::ok) {
                if let Ok(value) = serde_json::from_slice::<Value>(&message)
                    && send.send(value).is_err()
                {
                    break;
                }
            }
        });
        Ok(Self {
            child,
            commands,
            messages,
            next: 0,
            dir,
        })
    }

    /// Sends `method` (to the page of `session`, or to the browser) and waits for its
    /// answer, skipping events.
    fn call(
        &mut self,
        session: Option<&str>,
        method: &str,
        params: Value,
    ) -> Result<Value, String> {
        self.next += 1;
        let id = self.next;
        let mut message = json!({ "id": id, "method": method, "params": params });
        if let Some(session) = session {
            message["sessionId"] = json!(session);
        }
        let mut bytes = serde_json::to_vec(&message).map_err(|e| e.to_string())?;
        bytes.push(0);
        self.commands
            .write_all(&bytes)
            .map_err(|e| format!("{method}: the browser is gone ({e}); {}", self.log()))?;
        loop {
            let answer = match self.messages.recv_timeout(ANSWER) {
                Ok(answer) => answer,
                Err(RecvTimeoutError::Timeout) => return Err(format!("{method}: no answer")),
                Err(RecvTimeoutError::Disconnected) => {
                    return Err(format!("{method}: the browser is gone; {}", self.log()));
                }
            };
            if answer["id"].as_u64() != Some(id) {
                continue;
            }
            if let Some(error) = answer.get("error") {
                return Err(format!("{method}: {error}"));
            }
            return Ok(answer["result"].clone());
        }
    }

    /// Opens `url` in a new page; returns the page's session. (The window is 807 pixels
    /// high for a page of 720: headless Chromium keeps 87 of them for itself.)
    pub fn open(&mut self, url: &str) -> Result<String, String> {
        let target = self.call(None, "Target.createTarget", json!({ "url": url }))?;
        let target = target["targetId"].as_str().ok_or("no page")?.to_owned();
        let attached = self.call(
            None,
            "Target.attachToTarget",
            json!({ "targetId": target, "flatten": true }),
        )?;
        Ok(attached["sessionId"]
            .as_str()
            .ok_or("no session")?
            .to_owned())
    }

    /// The string `expression` evaluates to in the page.
    pub fn evaluate(&mut self, session: &str, expression: &str) -> Result<String, String> {
        let result = self.call(
            Some(session),
            "Runtime.evaluate",
            json!({ "expression": expression, "returnByValue": true }),
        )?;
        Ok(result["result"]["value"].as_str().unwrap_or("").to_owned())
    }

    /// A mouse event in the page: `kind` is `mouseMoved`, `mousePressed` or
    /// `mouseReleased`, `buttons` the buttons held (1: the left one).
    pub fn mouse(
        &mut self,
        session: &str,
        kind: &str,
        at: [f32; 2],
        button: &str,
        buttons: u32,
    ) -> Result<(), String> {
        self.call(
            Some(session),
            "Input.dispatchMouseEvent",
            json!({
                "type": kind,
                "x": at[0],
                "y": at[1],
                "button": button,
                "buttons": buttons,
                "clickCount": u32::from(kind != "mouseMoved"),
            }),
        )
        .map(|_| ())
    }

    /// The mouse wheel turned at `at` by `delta_y` pixels (down for positive).
    pub fn wheel(&mut self, session: &str, at: [f32; 2], delta_y: f32) -> Result<(), String> {
        self.call(
            Some(session),
            "Input.dispatchMouseEvent",
            json!({
                "type": "mouseWheel",
                "x": at[0],
                "y": at[1],
                "deltaX": 0,
                "deltaY": delta_y,
            }),
        )
        .map(|_| ())
    }

    /// The page as the browser shows it, a PNG.
    pub fn screenshot(&mut self, session: &str) -> Result<Vec<u8>, String> {
        let shot = self.call(
            Some(session),
            "Page.captureScreenshot",
            json!({ "format": "png" }),
        )?;
        let data = shot["data"].as_str().ok_or("no screenshot")?;
        base64::engine::general_purpose::STANDARD
            .decode(data)
            .map_err(|e| format!("the screenshot: {e}"))
    }

    /// The end of the browser's log, to say why it went away.
    fn log(&self) -> String {
        let log = std::fs::read_to_string(self.dir.join("chromium.log")).unwrap_or_default();
        let tail: Vec<&str> = log.lines().rev().take(10).collect();
        format!(
            "chromium's log ends: {}",
            tail.into_iter().rev().collect::<Vec<_>>().join(" / ")
        )
    }
}

impl Drop for Browser {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}
