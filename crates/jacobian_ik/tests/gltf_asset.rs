//! The committed `assets/kyle_robot.glb` is what the generator writes today: regenerate
//! it with `cargo run -p jacobian_ik --example export_kyle_gltf` after changing the rig.

#[path = "../examples/export_kyle_gltf.rs"]
#[allow(dead_code)]
mod export_kyle_gltf;

#[test]
fn the_committed_glb_matches_the_generator() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets/kyle_robot.glb");
    let committed = std::fs::read(path).expect("assets/kyle_robot.glb");
    let generated = export_kyle_gltf::kyle_glb();
    assert!(
        committed == generated,
        "assets/kyle_robot.glb is stale ({} bytes committed, {} generated): run `cargo run -p jacobian_ik --example export_kyle_gltf`",
        committed.len(),
        generated.len()
    );
}
