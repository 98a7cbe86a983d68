//! The committed `assets/humanoid.glb` is what the generator writes today: regenerate it
//! with `cargo run --example export_humanoid_gltf --features rigs` after changing the
//! mannequin or its clips.

#[path = "../examples/export_humanoid_gltf.rs"]
#[allow(dead_code)]
mod export_humanoid_gltf;

#[test]
fn the_committed_glb_matches_the_generator() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/humanoid.glb");
    let committed = std::fs::read(path).expect("assets/humanoid.glb");
    let generated = export_humanoid_gltf::humanoid_glb();
    assert!(
        committed == generated,
        "assets/humanoid.glb is stale ({} bytes committed, {} generated): run `cargo run --example export_humanoid_gltf --features rigs`",
        committed.len(),
        generated.len()
    );
}
