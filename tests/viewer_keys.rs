//! The viewer driven by real key presses (xdotool's XTEST events under Xvfb), as a user would: each
//! key says on screen (and in the terminal) what it did, and F12 saves into the captures folder.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::process::Command;

#[test]
fn keys_say_what_they_did_and_f12_saves_into_the_captures_folder() {
    let captures = tempfile::tempdir().unwrap();
    let script = format!(
        r#"
        "{bin}" view house --exit-after 30 --target-fps 0 --captures "{dir}" > "{dir}/stdout.txt" 2>&1 &
        viewer=$!
        window=$(xdotool search --sync --onlyvisible --name heritage-lod | head -1)
        # No window manager under Xvfb to give the window the keyboard: give it by hand.
        xdotool windowfocus --sync "$window"
        xdotool mousemove --window "$window" 200 200
        sleep 4
        xdotool key F12; sleep 2
        xdotool key g; sleep 1
        xdotool keydown w; sleep 3; xdotool keyup w; sleep 1
        xdotool key equal; sleep 1
        xdotool key g; sleep 1
        xdotool key c; sleep 1
        xdotool key Home; sleep 1
        wait $viewer
        "#,
        bin = env!("CARGO_BIN_EXE_heritage-lod"),
        dir = captures.path().display(),
    );
    let status = Command::new("xvfb-run")
        .args(["-a", "-s", "-screen 0 800x450x24", "bash", "-c", &script])
        .status()
        .expect("xvfb-run must be installed (tests/install-deps.sh)");
    let stdout = std::fs::read_to_string(captures.path().join("stdout.txt")).unwrap();
    assert!(status.success(), "{stdout}");
    let shots: Vec<_> = std::fs::read_dir(captures.path())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "png"))
        .collect();
    assert_eq!(
        shots.len(),
        1,
        "one screenshot in the captures folder: {stdout}"
    );
    assert!(
        stdout.contains(&format!("screenshot: {}", shots[0].display())),
        "the notice names the file with its full path: {stdout}"
    );
    for said in [
        "walking: on the ground and the floors",
        "speed 1.8 m/s",
        "flying (G walks)",
        "flying through walls and under the ground",
        "back to the starting view",
    ] {
        assert!(stdout.contains(said), "{said:?} not said: {stdout}");
    }
}
