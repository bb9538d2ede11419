//! Any bytes as a `.glb` or `.gltf`: the importer gives a mesh or an error, never panics, and a
//! mesh's indices are in range and its positions finite.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let dir = std::env::temp_dir().join(format!("heritage-lod-fuzz-{}", std::process::id()));
    let _ = std::fs::create_dir_all(&dir);
    let name = if data.first() == Some(&b'{') {
        "model.gltf"
    } else {
        "model.glb"
    };
    let path = dir.join(name);
    if std::fs::write(&path, data).is_err() {
        return;
    }
    if let Ok(mesh) = heritage_lod::mesh::gltf_load::load_gltf(&path) {
        let n = mesh.vertices.len() as u32;
        assert!(mesh.indices.iter().all(|&i| i < n), "index out of range");
        assert!(mesh.indices.len() % 3 == 0);
        assert!(mesh
            .vertices
            .iter()
            .all(|v| v.position.iter().all(|c| c.is_finite())));
    }
});
