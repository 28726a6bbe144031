//! Writes our MSH output where a developer can feed it to Gmsh by hand
//! (`CADAPT_KEEP_MSH=dir cargo test --test gmsh_reads_ours`); checks our own re-read.

mod common;

#[test]
fn written_msh_is_rereadable_and_optionally_kept() {
    let m = common::read("models/baffle/baffle.msh").mesh;
    let dir = tempfile::tempdir().unwrap();
    let keep = std::env::var_os("CADAPT_KEEP_MSH").map(std::path::PathBuf::from);
    let out = keep.unwrap_or_else(|| dir.path().to_path_buf());
    for (name, enc) in [
        ("ours_ascii.msh", cadapt::io::msh::Encoding::Ascii),
        ("ours_binary.msh", cadapt::io::msh::Encoding::Binary),
    ] {
        let p = out.join(name);
        cadapt::io::msh::write(&p, &m, enc).unwrap();
        let back = cadapt::io::read_mesh(&p).unwrap();
        assert!(back.mesh.check().is_empty());
    }
}
