//! Progress bars on standard error for work that takes seconds or more (indicatif hides them when
//! standard error is not a terminal, so logs and tests stay clean). Ctrl-C stops such work: no
//! handler is installed, so the default one ends the process, and nothing is written half-done
//! (outputs are written atomically).

/// A bar over `total` steps with the time spent and left; `units` names the steps
/// ("runs", "rows").
pub fn bar(total: u64, units: &str) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(total);
    let template =
        format!("{{bar:30}} {{pos}}/{{len}} {units}, {{elapsed}} spent, ETA {{eta}}: {{msg}}");
    if let Ok(style) = indicatif::ProgressStyle::with_template(&template) {
        bar.set_style(style);
    }
    bar
}

/// Work smaller than this many samples runs without a bar (it finishes in well under a second).
pub const BAR_FROM_SAMPLES: u64 = 1 << 23;
