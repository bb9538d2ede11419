//! The viewer's keys: one table for the panel's key list and `view --help`.

/// Key (or mouse action) and what it does, in the order a newcomer needs them.
pub const KEYS: &[(&str, &str)] = &[
    ("right mouse drag", "look around"),
    ("W A S D", "move forward, left, back, right"),
    ("E / Q", "up / down (flying)"),
    ("Shift", "flying: 8× faster; walking: run"),
    (
        "scroll, + / −",
        "speed ×1.25 / ÷1.25 (flying and walking keep their own)",
    ),
    ("G", "walk on the ground and the floors (up stairs) / fly"),
    (
        "C",
        "flying: pass through walls and under the ground / collide again",
    ),
    ("Home", "back to the starting view"),
    ("L", "terrain and object LOD on / off"),
    (
        "X",
        "exposure: adapt to the view (eye) / fixed ×1 (as `render`)",
    ),
    (
        "R",
        "record the camera path / stop and save it (captures folder)",
    ),
    ("F12", "save a screenshot (captures folder)"),
    ("F1", "show / hide the panel"),
    ("Esc", "quit"),
];

/// The key list as `view --help` prints it after the flags.
pub fn help_text() -> String {
    let width = KEYS
        .iter()
        .map(|(k, _)| k.chars().count())
        .max()
        .unwrap_or(0);
    let mut text = String::from("Keys in the window:\n");
    for (key, what) in KEYS {
        let pad = width - key.chars().count();
        text.push_str(&format!("  {key}{}  {what}\n", " ".repeat(pad)));
    }
    text.push_str(
        "Screenshots and recorded paths go to the captures folder (--captures; the panel names it).",
    );
    text
}
