//! Short notices of what just happened, shown at the bottom of the window for a few seconds (and
//! printed, so a terminal keeps them).

use std::collections::VecDeque;
use std::time::{Duration, Instant};

/// How long a notice stays on screen.
pub const NOTICE_TIME: Duration = Duration::from_secs(4);
/// Notices shown at once at most (the oldest go first).
const MOST: usize = 4;

#[derive(Debug, Default)]
pub struct Notices {
    shown: VecDeque<(Instant, String)>,
}

impl Notices {
    /// Shows `text` now and prints it.
    pub fn say(&mut self, text: impl Into<String>) {
        let text = text.into();
        println!("{text}");
        self.shown.push_back((Instant::now(), text));
        while self.shown.len() > MOST {
            self.shown.pop_front();
        }
    }

    /// The notices still on screen at `now`, oldest first.
    pub fn current(&mut self, now: Instant) -> Vec<String> {
        self.shown
            .retain(|(at, _)| now.saturating_duration_since(*at) < NOTICE_TIME);
        self.shown.iter().map(|(_, t)| t.clone()).collect()
    }
}
