//! Any text as a scene file: it loads or gives an error, never panics.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    // Next to the bundled scenes, so that the paths the fuzzer finds in them resolve.
    let scenes = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/scenes");
    let path = scenes.join(format!(".fuzz-{}.toml", std::process::id()));
    if std::fs::write(&path, data).is_err() {
        return;
    }
    let _ = heritage_lod::scene::load_scene(&path);
    let _ = std::fs::remove_file(&path);
});
